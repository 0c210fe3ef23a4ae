# Parameters of the whole graph, one section per node; "/**" applies to all.
/**:
  ros__parameters: {}

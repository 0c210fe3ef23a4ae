# Graph-wide parameters: "/**" applies to every node `aem` starts (before each package's
# own config/<package>.yaml and the command line's --param overrides).
/**:
  ros__parameters: {}

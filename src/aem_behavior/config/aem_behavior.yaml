# Default parameters of aem_behavior_node; launch files load this file.
aem_behavior_node:
  ros__parameters: {}

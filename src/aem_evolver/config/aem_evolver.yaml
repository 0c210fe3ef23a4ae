# Default parameters of aem_evolver_node; launch files load this file.
aem_evolver_node:
  ros__parameters: {}

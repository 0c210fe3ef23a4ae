# Default parameters of khepera_sim_node; launch files load this file.
khepera_sim_node:
  ros__parameters: {}

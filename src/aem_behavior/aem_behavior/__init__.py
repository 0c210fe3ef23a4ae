"""AEM behaviour: 72-state discretisation, genome format, episode runner and ROS node."""

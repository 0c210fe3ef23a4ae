"""Environment recognizer: chain code, 1-NN case base and ROS node."""

"""Genome evolver: GA operators and loop, fitness, fast kernel, evaluators, ROS node."""

"""The arm: its model (eq. 1), integration, metrics and the paper's cases; no ROS, no laws."""

"""The arm and the laws together, offline: many closed loops at once; no ROS."""

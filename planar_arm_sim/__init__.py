"""planar_arm_sim: the planar two-link arm of the paper and its four set-point laws."""

__version__ = '0.1.0'

"""The tools: the ``planar_arm`` commands (simulate, validate, demo, analyze, reproduce, ...)."""

"""``python -m planar_arm_sim.tools.bench ping|pong``: the ping-pong's processes."""

from planar_arm_sim.tools.bench import main

raise SystemExit(main())

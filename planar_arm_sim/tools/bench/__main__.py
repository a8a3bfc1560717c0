"""``python -m planar_arm_sim.tools.bench [options]``: the ``planar_arm bench`` command."""

import argparse

from planar_arm_sim.tools.bench import add_arguments, HELP, main

parser = argparse.ArgumentParser(prog='planar_arm bench', description=HELP)
add_arguments(parser)
raise SystemExit(main(parser.parse_args()))

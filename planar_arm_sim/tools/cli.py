"""``planar_arm``: the offline tools (validate, simulate, reproduce) and the ROS demo.

Exit codes: 0 success / accepted, 1 refused by the gain conditions, 2 bad input,
3 the simulation stopped (non-finite state).
"""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from planar_arm_sim.arm.integrate import DEFAULT_DT
from planar_arm_sim.arm.model import ModelError
from planar_arm_sim.arm.presets import PRESETS
from planar_arm_sim.controllers.conditions import GainError
from planar_arm_sim.controllers.laws import LAW_NAMES, LawError
from planar_arm_sim.errors import EXIT_BAD_INPUT, UsageError
from planar_arm_sim.tools import simulate, validate
from planar_arm_sim.tools.arguments import add_gain_arguments


# --- reproduce, demo: separate modules (matplotlib, rclpy are imported only there) ------------

def cmd_reproduce(args: argparse.Namespace) -> int:
    from planar_arm_sim.tools.reproduce import reproduce
    return reproduce(args.out, dt=args.dt, figures=not args.no_figures)


def _namespace(text: str) -> str:
    from planar_arm_sim.nodes.ros_common import namespace_arg
    try:
        return namespace_arg(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def cmd_demo(args: argparse.Namespace) -> int:
    from planar_arm_sim.tools.demo import run_demo
    return run_demo(args)


def cmd_analyze(args: argparse.Namespace) -> int:
    from planar_arm_sim.tools.analyze import run_analyze
    return run_analyze(args)


def cmd_bench(args: argparse.Namespace) -> int:
    from planar_arm_sim.tools.bench import run_bench
    return run_bench(args)


def cmd_sweep(args: argparse.Namespace) -> int:
    from planar_arm_sim.tools.sweep import cli_sweep
    return cli_sweep(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='planar_arm', description='The planar two-link arm of the paper: validate gains, '
        'simulate the closed loop, reproduce Figs. 2-8, run the ROS demo.')
    sub = parser.add_subparsers(dest='command', required=True)

    p = sub.add_parser('validate', help='check gains against the conditions of contract §3')
    add_gain_arguments(p)
    p.add_argument('--dt', type=float, default=None,
                   help='step of the sampled loop for the zero-order-hold check, s (0.001)')
    p.add_argument('--suggest', action='store_true',
                   help='print the nearest gains that pass (always in --json)')
    p.add_argument('--margin', type=float, default=0.05,
                   help='margin of the suggestion, fraction of each bound (0.05)')
    p.add_argument('--model-range', action='append', metavar='NAME=LOW:HIGH',
                   help='a range of a plant parameter, e.g. m2=1:1.5 (repeatable): the verdict '
                   'is for every arm in the box')
    p.add_argument('--controller-model', help="params file for the controller's model "
                   "(model mismatch); default: the plant's (--model)")
    p.add_argument('--sim-duration', type=float, default=20.0,
                   help='s of the simulated run next to the steady-state error (20)')
    p.add_argument('--json', action='store_true')
    p.set_defaults(func=validate.main)

    p = sub.add_parser('simulate', help='closed loop offline (RK4, zero-order hold)')
    add_gain_arguments(p)
    p.add_argument('--controller-model', help="params file for the controller's model "
                   "(model mismatch); default: the plant's")
    p.add_argument('--q0-deg', help='initial joint position, deg (default 0,0)')
    p.add_argument('--duration', type=float, default=20.0, help='s (default 20)')
    p.add_argument('--dt', type=float, default=None, help='integration step, s (default 0.001)')
    p.add_argument('--no-enforce', action='store_true', help='run gains the validator refuses')
    p.add_argument('--json', action='store_true')
    p.add_argument('--csv', help='write the trajectory to this CSV file')
    p.set_defaults(func=simulate.main)

    p = sub.add_parser('reproduce', help='the seven paper cases: table and figures')
    p.add_argument('--out', default='out/reproduce', help='output directory')
    p.add_argument('--dt', type=float, default=DEFAULT_DT)
    p.add_argument('--no-figures', action='store_true', help='skip the PNG figures')
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser('demo', help='plant + controller nodes in closed loop over DDS')
    # The arguments of launch/arm.launch.py (preset, params_file, mode, namespace, record).
    p.add_argument('--preset', choices=PRESETS, default='fig4',
                   help='paper case, config/paper/PRESET.yaml (default fig4)')
    p.add_argument('--params-file', help='a params file for both nodes; replaces --preset')
    p.add_argument('--mode', choices=('lockstep', 'realtime'),
                   help="plant mode (default: the params file's; lockstep in every preset)")
    p.add_argument('--namespace', default='', help='namespace of the pair (default: the root)')
    p.add_argument('--record', help='also record the run to this rosbag2 directory')
    p.add_argument('--duration', type=float, default=10.0, help='sim seconds (default 10)')
    p.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID (default: a free one)')
    p.add_argument('--composed', action='store_true',
                   help='run both nodes (and the recorder) in one process, one executor: the '
                   '`arm` executable')
    p.add_argument('--no-clock', action='store_true',
                   help='the plant does not publish /clock (publish_clock:=false) and the '
                   'controller runs on wall time: for a second pair in a shared domain')
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser('analyze', help='metrics, parameter changes and figure of a rosbag2 bag')
    p.add_argument('bag', metavar='BAG_DIR', help='rosbag2 directory (MCAP or sqlite3)')
    p.add_argument('--json', action='store_true', help='the simulate --json fields, and more')
    p.add_argument('--plot', metavar='FILE.png', help="draw q, q' and U against sim time, "
                   'with q_d, the settle band and the settle time')
    p.add_argument('--compare-offline', action='store_true',
                   help='also run simulate with the parameters found in the bag, from its first '
                   'state: the largest difference (and a dotted overlay with --plot)')
    p.add_argument('--qd-deg', help="set-point, joint deg (default: the controller's "
                   'q_desired from /parameter_events, else 90,-135)')
    p.add_argument('--namespace', type=_namespace, default='/',
                   help='the pair to analyse: <ns>/joint_states, <ns>/effort_controller/'
                   'commands and the parameters of <ns>/planar_arm_controller (default /)')
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser('bench', help='every hot path against its floor; writes BENCHMARKS.md')
    p.add_argument('--quick', action='store_true', help='short runs (< 1 min); writes nothing '
                   'unless --write')
    p.add_argument('--json', action='store_true', help='print the figures as JSON')
    p.add_argument('--write', metavar='FILE.md', help='the Markdown report (default: '
                   'BENCHMARKS.md, none with --quick)')
    p.add_argument('--only', help='comma-separated sections: laws,offline,dds,loop,batch,'
                   'equilibria')
    p.add_argument('--logs', help='directory for the output of the node processes')
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser('sweep', help='a gain grid: validator accepts vs converges (CSV, PNG)')
    p.add_argument('--law', required=True, help=f'one of {", ".join(LAW_NAMES)}')
    p.add_argument('--kp-grid', help='diag(Kp) grid: START:STOP:NUM (both entries) or '
                   'X0:X1:NX,Y0:Y1:NY, e.g. --kp-grid=-30:-1:40')
    p.add_argument('--kv-grid', help='diag(Kv) grid, same form')
    p.add_argument('--kp', help="base Kp, 4 numbers row-major (default: the law's paper case)")
    p.add_argument('--kv', help='base Kv, 4 numbers row-major')
    p.add_argument('--q0-deg', help='initial joint position, deg (default 0,0)')
    p.add_argument('--qd-deg', help='desired joint position, deg (default 90,-135)')
    p.add_argument('--duration', type=float, default=20.0, help='sim s per gain set (20)')
    p.add_argument('--dt', type=float, default=DEFAULT_DT, help='integration step, s (0.001)')
    p.add_argument('--tol-deg', type=float, default=0.1, help='converged: |q - q_d| (deg) and '
                   "|q'| (deg/s) within this at the end (0.1)")
    p.add_argument('--velocity-bound', type=float, default=1.0,
                   help="|q'| bound for k_c of eq. (94), rad/s (1.0)")
    p.add_argument('--workers', type=int, default=1, help='local processes (1)')
    p.add_argument('--scheduler', metavar='ADDRESS', help='a dask.distributed scheduler, e.g. '
                   'tcp://127.0.0.1:8786 (optional extra)')
    p.add_argument('--out', default='out/sweep', help='output directory (out/sweep)')
    p.add_argument('--no-plot', action='store_true', help='CSV only')
    p.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')
    p.add_argument('--json', action='store_true', help='print the summary as JSON')
    p.set_defaults(func=cmd_sweep)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (UsageError, GainError, ModelError, LawError, ValueError) as err:
        print(f'planar_arm {args.command}: error: {err}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as err:  # a file named on the command line: missing, a directory, ...
        print(f'planar_arm {args.command}: error: {err}', file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == '__main__':
    sys.exit(main())

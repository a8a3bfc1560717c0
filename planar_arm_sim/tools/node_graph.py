"""``make node-graph``: docs/node_graph.png, the nodes with their topics, services, parameters.

The facts come from the nodes themselves: a plant and a controller are built (on a ROS domain of
their own, loopback only) and asked for their publishers, subscriptions, services and declared
parameters, so the picture follows the code. robot_state_publisher, rviz2 and the recorder are
drawn with what ``arm.launch.py`` connects them to. matplotlib only (no graphviz).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planar_arm_sim.errors import OutputPathError
from planar_arm_sim.core.names import (
    CLOCK_TOPIC, COMMANDS_TOPIC, END_EFFECTOR_TOPIC, JOINT_STATES_TOPIC, PARAMETER_EVENTS_TOPIC)
from planar_arm_sim.core.paths import output_path
from planar_arm_sim.tools.interface_tables import private_pair, STANDARD_SERVICES, type_name

DEFAULT_OUT = 'docs/node_graph.png'
INHERITED_PARAMETERS = ('use_sim_time', 'start_type_description_service')


@dataclass
class NodeFacts:
    """What one node offers on the ROS graph."""

    name: str
    publishes: dict[str, str] = field(default_factory=dict)  # topic -> type
    subscribes: dict[str, str] = field(default_factory=dict)
    services: dict[str, str] = field(default_factory=dict)
    parameters: list[str] = field(default_factory=list)


def facts_of(node: Any) -> NodeFacts:
    facts = NodeFacts(node.get_name())
    for pub in node.publishers:
        if pub.topic_name not in ('/rosout', PARAMETER_EVENTS_TOPIC):
            facts.publishes[pub.topic_name] = type_name(pub.msg_type)
    for sub in node.subscriptions:
        if sub.topic_name != PARAMETER_EVENTS_TOPIC:
            facts.subscribes[sub.topic_name] = type_name(sub.msg_type)
    for srv in node.services:
        short = srv.srv_name.rsplit('/', 1)[-1]
        if short not in STANDARD_SERVICES:
            facts.services[srv.srv_name] = type_name(srv.srv_type)
    facts.parameters = sorted(n for n in node.list_parameters([], 0).names
                              if n not in INHERITED_PARAMETERS)
    return facts


def collect() -> tuple[NodeFacts, NodeFacts]:
    """Build a plant and a controller on a private context and read their interfaces."""
    with private_pair() as (plant, controller):
        return facts_of(plant), facts_of(controller)


def _parameter_lines(names: list[str]) -> list[str]:
    model = [n for n in names if n.startswith('model.')]
    rest = [n for n in names if not n.startswith('model.')]
    lines = rest + ([f'model.{{{", ".join(n[6:] for n in model)}}}'] if model else [])
    return lines


def draw(plant: NodeFacts, controller: NodeFacts, path: str | Path) -> Any:
    """Draw node boxes (services, parameters inside) and topic arrows with their types."""
    from matplotlib.figure import Figure  # no pyplot: no global backend state
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

    fig = Figure(figsize=(12.5, 8.6), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, 125)
    ax.set_ylim(0, 86)
    ax.axis('off')

    def box(x, y, w, h, title, lines, color, dashed=False):
        ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle='round,pad=0.6', fc=color,
                                    ec='0.25', lw=1.2, ls='--' if dashed else '-'))
        ax.text(x + w / 2, y + h - 1.6, title, ha='center', va='top', fontsize=11,
                weight='bold')
        ax.text(x + 1.2, y + h - 5.2, '\n'.join(lines), ha='left', va='top', fontsize=7.6,
                family='monospace', linespacing=1.35)

    def arrow(a, b, label, ty, color='0.15', rad=0.0, label_at=0.5, dy=1.2):
        ax.add_patch(FancyArrowPatch(a, b, arrowstyle='-|>', mutation_scale=14, lw=1.4,
                                     color=color, connectionstyle=f'arc3,rad={rad}'))
        x = a[0] + (b[0] - a[0]) * label_at
        y = a[1] + (b[1] - a[1]) * label_at
        ax.text(x, y + dy, f'{label}\n{ty}', ha='center', va='bottom', fontsize=8,
                color=color, bbox={'fc': 'white', 'ec': 'none', 'alpha': 0.85, 'pad': 0.5})

    def node_lines(f: NodeFacts) -> list[str]:
        lines = ['services:'] + [f'  {s}  ({t.rsplit("/", 1)[-1]})'
                                 for s, t in sorted(f.services.items())]
        lines += ['parameters:'] + [f'  {p}' for p in _parameter_lines(f.parameters)]
        return lines

    # the pair
    box(4, 24, 40, 36, f'/{plant.name}  (plant)', node_lines(plant), '#dbe8f6')
    box(81, 24, 40, 36, f'/{controller.name}  (controller)', node_lines(controller),
        '#fde3c8')
    state = next(t for t in plant.publishes if t.endswith(JOINT_STATES_TOPIC))
    command = next(t for t in controller.publishes if t.endswith(COMMANDS_TOPIC))
    arrow((45, 50), (80, 50), state, plant.publishes[state], color='tab:blue')
    arrow((80, 34), (45, 34), command, controller.publishes[command], color='tab:orange')
    clock = next(t for t in plant.publishes if t.endswith(CLOCK_TOPIC))
    arrow((45, 42), (80, 42), clock + '  (sim time)', plant.publishes[clock], color='0.35')

    # what launch adds around it
    box(4, 68, 40, 12, 'recorder  (record:=DIR)',
        ['rosbag2 (MCAP/sqlite3) of', '  joint_states, commands, clock,', '  parameter_events'],
        '#eeeeee', dashed=True)
    box(49, 68, 25, 12, 'robot_state_publisher', ['(rviz:=true)', 'URDF: robot_description',
                                                  'joint_states -> /tf'], '#eeeeee',
        dashed=True)
    box(85, 68, 36, 12, 'rviz2  (rviz:=true)', ['RobotModel, TF,', 'end-effector point',
                                                '(rviz/planar_arm.rviz)'], '#eeeeee',
        dashed=True)
    arrow((24, 61), (24, 67), '', '', color='0.5')
    arrow((44.5, 61), (51, 67), '', '', color='tab:blue')
    ax.text(47, 64.8, state, ha='right', fontsize=8, color='tab:blue')
    arrow((75, 74), (84, 74), '', '', color='0.5')
    ax.text(79.7, 75.0, '/tf\n/robot_\ndescription', ha='center', va='bottom', fontsize=6.8,
            color='0.4')
    tip = next(t for t in plant.publishes if t.endswith(END_EFFECTOR_TOPIC))
    arrow((45, 57), (100, 67), tip, plant.publishes[tip], color='tab:red', label_at=0.5,
          dy=0.4)

    # topics for any tool
    diag = sorted({t for f in (plant, controller) for t in f.publishes if 'diagnostics' in t})
    ax.text(62.5, 14.5,
            f'both publish {", ".join(diag)} (diagnostic_msgs/msg/DiagnosticArray) and '
            '/parameter_events; both offer the parameter services of rclpy\n'
            '(get/set/list/describe_parameters, set_parameters_atomically: `ros2 param`). '
            'Every change of the gains, law or model of the controller is checked\n'
            'against the conditions of the paper before it is applied; refusals name the '
            'condition, the value and the bound.',
            ha='center', va='top', fontsize=8.5, color='0.2')
    ax.text(62.5, 3.5, 'planar_arm_sim nodes: `ros2 launch planar_arm_sim arm.launch.py` '
            '(dashed: optional)  -  generated by `make node-graph` from the nodes themselves',
            ha='center', fontsize=8, color='0.45')
    fig.savefig(path)
    return fig


def main(argv: list[str] | None = None) -> int:
    import argparse
    p = argparse.ArgumentParser(prog='python -m planar_arm_sim.tools.node_graph',
                                description=__doc__)
    p.add_argument('--out', default=DEFAULT_OUT, help=f'PNG to write (default {DEFAULT_OUT})')
    args = p.parse_args(argv)
    try:
        out = output_path(args.out, '--out', parents=True)
    except OutputPathError as err:
        p.error(str(err))
    plant, controller = collect()
    out.parent.mkdir(parents=True, exist_ok=True)
    draw(plant, controller, args.out)
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

"""The plant and a controller on a paper case: ``ros2 launch planar_arm_sim arm.launch.py``.

    ros2 launch planar_arm_sim arm.launch.py                       # Fig. 4, lockstep
    ros2 launch planar_arm_sim arm.launch.py preset:=fig7 rviz:=true
    ros2 launch planar_arm_sim arm.launch.py params_file:=my.yaml mode:=realtime
    ros2 launch planar_arm_sim arm.launch.py namespace:=arm1 record:=bags/arm1
    ros2 launch planar_arm_sim arm.launch.py namespace:=arm2 publish_clock:=false  # a second arm
    ros2 launch planar_arm_sim arm.launch.py --show-args            # every argument, documented

``planar_arm demo`` is the PyPI-only equivalent (no launch, no RViz): the same arguments as
options (--preset, --params-file, --mode, --namespace, --record; publish_clock:=false is
--no-clock), plus --duration.
"""

from pathlib import Path
import tempfile

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from planar_arm_sim.core.launch_support import (
    DEFAULT_PRESET, frame_prefix, LaunchArgumentError, namespace, pair_parameters, recorder_topics,
    rviz_config)
from planar_arm_sim.core.names import CONTROLLER_NODE, PLANT_NODE, RECORDER_NODE
from planar_arm_sim.core.params import arm_description
from planar_arm_sim.core.paths import output_path
from planar_arm_sim.core.plant import MODES
from planar_arm_sim.core.presets import NAMES
from planar_arm_sim.errors import ConfigError

PACKAGE = 'planar_arm_sim'
# The recorder closes its bag on SIGINT (MCAP summary, metadata.yaml): give it time before
# launch escalates to SIGTERM.
RECORDER_SIGTERM_TIMEOUT_S = '15'


def _pair(context):
    """Return the nodes, once the arguments are known (the params file is read here)."""
    arg = {name: LaunchConfiguration(name).perform(context) for name in
           ('preset', 'params_file', 'mode', 'namespace', 'record', 'publish_clock')}
    ns = namespace(arg['namespace'])
    # a relative namespace stays relative, so an including file's PushRosNamespace composes
    node_ns = ns if arg['namespace'].strip().startswith('/') else ns.lstrip('/')
    params = pair_parameters(arg['preset'], arg['params_file'], arg['mode'], ns,
                             arg['publish_clock'])
    actions = []
    if arg['record']:
        # a name the recorder would refuse stops the launch here: the plant would wait for it
        output_path(arg['record'], 'record', directory=True, new=True, error=LaunchArgumentError)
        # The recorder is part of the loop: the plant starts on its first acknowledgement and
        # never runs more than a window ahead of what it has written (a relative name: the
        # recorder runs in the pair's namespace).
        params[PLANT_NODE]['recorders'] = RECORDER_NODE
        actions.append(Node(
            package=PACKAGE, executable='recorder', name=RECORDER_NODE, namespace=node_ns,
            arguments=['-o', arg['record'], *recorder_topics(params[PLANT_NODE])],
            output='screen',
            sigterm_timeout=RECORDER_SIGTERM_TIMEOUT_S))
    # name + namespace given: launch_ros keys the parameter dictionaries by the node's fully
    # qualified name, so the pair gets its parameters in whatever namespace it runs.
    actions.append(Node(package=PACKAGE, executable='plant', name=PLANT_NODE, namespace=node_ns,
                        parameters=[params[PLANT_NODE]], output='screen'))
    actions.append(Node(package=PACKAGE, executable='controller', name=CONTROLLER_NODE,
                        namespace=node_ns, parameters=[params[CONTROLLER_NODE]], output='screen'))

    def shared(*parts: str) -> Path:
        """Return a file under share/planar_arm_sim (found through the ament index)."""
        return Path(PathJoinSubstitution([FindPackageShare(PACKAGE), *parts]).perform(context))

    rviz = IfCondition(LaunchConfiguration('rviz'))
    # the arm the plant simulates: a URDF preset's (or params file's), else the paper's
    try:
        urdf = arm_description(params[PLANT_NODE])
    except ConfigError as err:
        raise LaunchArgumentError(str(err)) from None
    if urdf is None:
        urdf = shared('urdf', 'planar_arm.urdf').read_text(encoding='utf-8')
    actions.append(Node(
        package='robot_state_publisher', executable='robot_state_publisher', namespace=node_ns,
        parameters=[{'robot_description': urdf, 'use_sim_time': True,
                     'frame_prefix': frame_prefix(ns)}],
        output='screen', condition=rviz))
    config = shared('rviz', 'planar_arm.rviz')
    if ns and LaunchConfiguration('rviz').perform(context).lower() in ('true', '1'):
        # the frames and topics of this pair
        with tempfile.NamedTemporaryFile('w', prefix='planar_arm_', suffix='.rviz',
                                         delete=False) as out:
            out.write(rviz_config(config.read_text(encoding='utf-8'), ns))
        config = Path(out.name)
    actions.append(Node(package='rviz2', executable='rviz2', namespace=node_ns,
                        arguments=['-d', str(config)], parameters=[{'use_sim_time': True}],
                        output='screen', condition=rviz))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument(
            'preset', default_value=DEFAULT_PRESET, choices=list(NAMES),
            description='the parameters of both nodes: a paper case config/paper/<preset>.yaml '
                        '(fig2 ... fig8; fig5 breaks the uniqueness condition on purpose) or an '
                        'example URDF arm config/urdf/<arm>_<law>.yaml'),
        DeclareLaunchArgument(
            'params_file', default_value='',
            description='a params file for both nodes (sections planar_arm_plant and '
                        'planar_arm_controller, or /** and /**/<node>); replaces the preset'),
        DeclareLaunchArgument(
            'mode', default_value='',
            description=f'plant mode, one of {", ".join(MODES)}; empty: as in the params '
                        'file (lockstep in every preset)'),
        DeclareLaunchArgument(
            'namespace', default_value='',
            description='namespace of the pair (e.g. arm1); empty: the root. With rviz, the '
                        'TF frames get the prefix <namespace>/'),
        DeclareLaunchArgument(
            'publish_clock', default_value='',
            description='true or false: the plant publishes /clock; empty: as in the params '
                        'file (true in every preset). With several arms in one graph, false on '
                        'all but one (a second /clock publisher is reported as an ERROR)'),
        DeclareLaunchArgument(
            'record', default_value='',
            description='record the run to this new rosbag2 directory with the recorder of '
                        "this package (MCAP): the pair's topics, /parameter_events and /clock "
                        'if this plant publishes it; empty: no recording'),
        DeclareLaunchArgument(
            'rviz', default_value='false', choices=['true', 'false'],
            description='also start robot_state_publisher (the URDF as robot_description) and '
                        'rviz2 with share/planar_arm_sim/rviz/planar_arm.rviz'),
        OpaqueFunction(function=_pair),
    ])

"""What ``launch/arm.launch.py`` and ``planar_arm demo`` share: the pair's parameters, names.

No ROS launch import here (launch/launch_ros are not on PyPI): the launch file and the PyPI-only
demo take the same arguments and start the same nodes with the same parameters, and tests check
both through these functions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from planar_arm_sim.core.presets import NAMES, preset_path
from planar_arm_sim.errors import LaunchArgumentError
from planar_arm_sim.core.names import (
    BASE_FRAME, CLOCK_TOPIC, CONTROLLER_NODE, END_EFFECTOR_TOPIC, namespace_parts, PLANT_NODE,
    resolve, TOPIC_TYPES)
from planar_arm_sim.core.plant import MODES, PLANT_TABLE
from planar_arm_sim.limits import DEFAULT_PRESET

# The launch arguments (launch/arm.launch.py) and the demo options with the same meaning.
# rviz is launch-only (rviz2 and robot_state_publisher are not PyPI packages); the demo's
# --duration and --domain-id have no launch counterpart (a launch runs until Ctrl-C, on the
# ROS_DOMAIN_ID of its environment).
SHARED_ARGUMENTS = ('preset', 'params_file', 'mode', 'namespace', 'record')
# Launch arguments whose demo option is spelt differently: publish_clock:=false is --no-clock.
DEMO_SPELLING = {'publish_clock': 'no_clock'}
BOOLEANS = {'true': True, 'false': False}


def namespace(text: str) -> str:
    """``'arm1'``, ``'/arm1/'`` -> ``'/arm1'``; ``''`` or ``'/'`` -> ``''`` (the root)."""
    try:
        return ''.join(f'/{p}' for p in namespace_parts(text))
    except ValueError as err:
        raise LaunchArgumentError(str(err)) from None


def frame_prefix(ns: str) -> str:
    """Return the TF prefix of a pair: ``'/arm1'`` -> ``'arm1/'`` (robot_state_publisher)."""
    return f'{ns.strip("/")}/' if ns.strip('/') else ''


def params_path(preset: str, params_file: str) -> Path:
    """``params_file`` if given, else the preset's file (config/paper/ or config/urdf/)."""
    if params_file:
        path = Path(params_file).expanduser()
        if not path.is_file():
            raise LaunchArgumentError(f'params_file {params_file!r} is not a file')
        return path
    if preset not in NAMES:
        raise LaunchArgumentError(f'preset must be one of {", ".join(NAMES)}; got {preset!r}')
    return preset_path(preset)


def node_parameters(doc: Any, node_name: str, ns: str = '') -> dict[str, Any]:
    """Return the ``ros__parameters`` a params file gives ``node_name`` in ``ns``.

    Sections are merged from the least to the most specific key: ``/**``, ``/**/<name>``, then
    ``<name>`` or ``/<name>`` (the paper presets' form: applied in any namespace, since the
    launch file and the demo apply the file to the pair they start), then ``<ns>/<name>``.
    """
    if not isinstance(doc, dict):
        raise LaunchArgumentError('a params file must be a YAML mapping of node names')
    keys = ['/**', '**', f'/**/{node_name}', node_name, f'/{node_name}']
    if ns:
        keys += [f'{ns.lstrip("/")}/{node_name}', f'{ns}/{node_name}']
    merged: dict[str, Any] = {}
    for key in keys:
        section = doc.get(key)
        if section is None:
            continue
        params = section.get('ros__parameters') if isinstance(section, dict) else None
        if not isinstance(params, dict):
            raise LaunchArgumentError(f'params file: {key!r} needs a ros__parameters mapping')
        merged.update(params)
    return merged


def pair_parameters(preset: str = DEFAULT_PRESET, params_file: str = '', mode: str = '',
                    ns: str = '', publish_clock: str = '') -> dict[str, dict[str, Any]]:
    """``{plant node name: params, controller node name: params}`` for one pair.

    ``mode`` and ``publish_clock`` (``true`` or ``false``), if not empty, override the file's;
    the plant's end-effector frame follows the namespace's TF prefix (as
    robot_state_publisher's ``frame_prefix``).
    """
    if mode and mode not in MODES:
        raise LaunchArgumentError(f'mode must be one of {", ".join(MODES)}; got {mode!r}')
    if publish_clock and publish_clock not in BOOLEANS:
        raise LaunchArgumentError(f'publish_clock must be {" or ".join(BOOLEANS)}; got '
                                  f'{publish_clock!r}')
    path = params_path(preset, params_file)
    try:
        doc = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError) as err:
        raise LaunchArgumentError(f'params file {path}: {err}') from None
    plant = node_parameters(doc, PLANT_NODE, ns)
    controller = node_parameters(doc, CONTROLLER_NODE, ns)
    if mode:
        plant['mode'] = mode
    if publish_clock:
        plant['publish_clock'] = BOOLEANS[publish_clock]
    if ns:
        plant['frame_id'] = frame_prefix(ns) + BASE_FRAME
    return {PLANT_NODE: plant, CONTROLLER_NODE: controller}


def recorder_topics(plant: dict[str, Any]) -> list[str]:
    """Return the topics to name to the recorder of a pair whose plant has these parameters.

    None named: the recorder's default set, the pair's topics and ``/clock``. A plant with
    ``publish_clock`` false leaves ``/clock`` to another arm, whose sim time is not this pair's:
    its bag holds the pair's topics (relative: they resolve in the recorder's namespace) and
    ``/parameter_events``, not the other plant's clock.
    """
    if plant.get('publish_clock', PLANT_TABLE['publish_clock'].default):
        return []
    return [t for t in TOPIC_TYPES if t != CLOCK_TOPIC]


def params_file_text(node_name: str, ns: str, params: dict[str, Any]) -> str:
    """Write a params file for one node, keyed by its fully qualified name (as launch_ros)."""
    return yaml.safe_dump({f'{ns}/{node_name}': {'ros__parameters': params}},
                          default_flow_style=None, sort_keys=True)


# Lines of rviz/planar_arm.rviz that name a frame or a topic: rewritten for a namespaced pair.
RVIZ_FIXED_FRAME = f'    Fixed Frame: {BASE_FRAME}'
RVIZ_TF_PREFIX = '      TF Prefix: ""'
RVIZ_TOPICS = ('/robot_description', resolve('', END_EFFECTOR_TOPIC))


def rviz_config(text: str, ns: str) -> str:
    """Rewrite the shipped RViz config for the pair in ``ns``: its frames and topics."""
    if not ns:
        return text
    prefix = frame_prefix(ns)
    lines = text.splitlines()
    out = []
    for line in lines:
        if line == RVIZ_FIXED_FRAME:
            line = f'    Fixed Frame: {prefix}{BASE_FRAME}'
        elif line == RVIZ_TF_PREFIX:
            line = f'      TF Prefix: {prefix.rstrip("/")}'
        else:
            for topic in RVIZ_TOPICS:
                if line.strip() == f'Value: {topic}':
                    line = line.replace(topic, ns + topic)
        out.append(line)
    return '\n'.join(out) + '\n'

"""docs/node_graph.png: read from the real nodes; every topic, service, parameter is drawn."""

from pathlib import Path

from planar_arm_sim.ros.controller_node import ControllerNode
from planar_arm_sim.tools.node_graph import draw, facts_of
from planar_arm_sim.ros.plant_node import PlantNode
from planar_arm_sim.core.names import END_EFFECTOR_TOPIC

REPO = Path(__file__).resolve().parent.parent


def test_node_graph_shows_every_topic_service_and_parameter(ros, tmp_path):
    plant, controller = facts_of(ros.add(PlantNode)), facts_of(ros.add(ControllerNode))
    assert plant.publishes['/' + END_EFFECTOR_TOPIC.lstrip('/')] == \
        'geometry_msgs/msg/PointStamped'
    assert plant.services and controller.services and 'kp' in controller.parameters
    fig = draw(plant, controller, tmp_path / 'graph.png')
    text = '\n'.join(t.get_text() for t in fig.axes[0].texts)
    for facts in (plant, controller):
        for topic, type_ in {**facts.publishes, **facts.subscribes}.items():
            assert topic in text, topic
            if 'diagnostics' not in topic:
                assert type_ in text, type_
        for service in facts.services:
            assert service in text, service
        for name in facts.parameters:
            assert name.removeprefix('model.') in text, name
    assert (tmp_path / 'graph.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert (REPO / 'docs' / 'node_graph.png').is_file()  # `make node-graph`, committed

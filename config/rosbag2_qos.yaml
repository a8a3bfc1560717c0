# QoS overrides for `ros2 bag record` (rosbag2 on Jazzy):
#   ros2 bag record --qos-profile-overrides-path \
#       $(ros2 pkg prefix planar_arm_sim)/share/planar_arm_sim/config/rosbag2_qos.yaml \
#       /joint_states /effort_controller/commands /clock /parameter_events
# The plant and the controller offer reliable + volatile (keep-last 5000, their repair buffer).
# rosbag2 adapts to what the publishers offer when it discovers a topic through them; this file
# makes the reliable, volatile request certain whichever it sees first, and deepens rosbag2's
# reader queue from 10 to 10000 so a burst is never cut short. A bag holds every state from
# t = 0 when the recorder is matched before the first state: start the plant with
# start_paused:=true and call ~/unpause once `ros2 bag record` runs (docs/wire.md). For a
# namespaced pair, prefix the two pair topics (e.g. /arm2/joint_states).
/joint_states:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/effort_controller/commands:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/clock:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile

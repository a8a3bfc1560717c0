# QoS overrides for `ros2 bag record` (rosbag2 on Jazzy) so a bag holds every sample from t = 0:
#   ros2 bag record --qos-profile-overrides-path config/rosbag2_qos.yaml \
#       /joint_states /effort_controller/commands /clock /parameter_events
# The plant and controller offer reliable + transient-local with a history of 5000 samples.
# Without this file rosbag2 already requests transient-local when it discovers the topic through
# its publisher (it adapts to what every publisher offers), but with a history of 10 and volatile
# when it first sees the topic through a subscriber (e.g. the controller started before the
# plant); this file makes both certain. For a namespaced pair, prefix the two pair topics
# (e.g. /arm2/joint_states).
/joint_states:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: transient_local
/effort_controller/commands:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: transient_local
/clock:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: transient_local

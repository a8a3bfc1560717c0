# Fig. 6: computed torque, pole design (70) with w = 2: gains (109a), (109b). Converges.
# Both nodes' parameters; q0 = [0, 0] deg, q_d = [90, -45] deg (link angles) = joint [pi/2, -3pi/4].
#   ros2 run planar_arm_sim plant --ros-args --params-file config/paper/fig6.yaml
#   ros2 run planar_arm_sim controller --ros-args --params-file config/paper/fig6.yaml
# Kp, Kv: 2x2 row-major, acting on the absolute-angle error phi = q - q_d (the paper's convention).
/**/planar_arm_plant:   # any namespace (-r __ns:=/arm2)
  ros__parameters:
    initial_positions: [0.0, 0.0]      # joint coordinates, rad
    initial_velocities: [0.0, 0.0]     # rad/s
    dt: 0.001                          # s
    mode: lockstep
/**/planar_arm_controller:
  ros__parameters:
    control_law: computed_torque
    kp: [-4.0, 0.0, 0.0, -4.0]
    kv: [-4.0, 0.0, 0.0, -4.0]
    q_desired: [1.5707963267948966, -2.356194490192345]   # joint coordinates, rad
    enforce_conditions: true

# Fig. 7: augmented PD + gravity, gains (113a), (113b) = (104). Converges.
# Both nodes' parameters; q0 = [0, 0] deg, q_d = [90, -45] deg (link angles) = joint [pi/2, -3pi/4].
#   ros2 run planar_arm_sim plant --ros-args --params-file config/paper/fig7.yaml
#   ros2 run planar_arm_sim controller --ros-args --params-file config/paper/fig7.yaml
# Kp, Kv: 2x2 row-major, acting on the absolute-angle error phi = q - q_d (the paper's convention).
/**/planar_arm_plant:   # any namespace (-r __ns:=/arm2)
  ros__parameters:
    initial_positions: [0.0, 0.0]      # joint coordinates, rad
    initial_velocities: [0.0, 0.0]     # rad/s
    dt: 0.001                          # s
    mode: lockstep
/**/planar_arm_controller:
  ros__parameters:
    control_law: augmented_pd
    kp: [-20.0, 5.0, 5.0, -10.0]
    kv: [-10.0, 5.0, 5.0, -20.0]
    q_desired: [1.5707963267948966, -2.356194490192345]   # joint coordinates, rad
    enforce_conditions: true

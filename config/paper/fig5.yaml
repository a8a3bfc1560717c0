# Fig. 5: PD + desired gravity, Kp (108) violates (54a). Enforcement is OFF on purpose:
# the arm settles at q_inf ~ [27.2468, -42.1061] deg (link angles), not at q_d.
# Both nodes' parameters; q0 = [0, 0] deg, q_d = [90, -45] deg (link angles) = joint [pi/2, -3pi/4].
#   ros2 run planar_arm_sim plant --ros-args --params-file config/paper/fig5.yaml
#   ros2 run planar_arm_sim controller --ros-args --params-file config/paper/fig5.yaml
# Kp, Kv: 2x2 row-major, acting on the absolute-angle error phi = q - q_d (the paper's convention).
/**/planar_arm_plant:   # any namespace (-r __ns:=/arm2)
  ros__parameters:
    initial_positions: [0.0, 0.0]      # joint coordinates, rad
    initial_velocities: [0.0, 0.0]     # rad/s
    dt: 0.001                          # s
    mode: lockstep
/**/planar_arm_controller:
  ros__parameters:
    control_law: pd_desired_gravity
    kp: [-10.0, -1.0, -1.0, -20.0]
    kv: [-2.0, -1.0, -1.0, -6.0]
    q_desired: [1.5707963267948966, -2.356194490192345]   # joint coordinates, rad
    enforce_conditions: false

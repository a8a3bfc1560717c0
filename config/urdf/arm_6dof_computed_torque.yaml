# arm_6dof_computed_torque: computed torque, eqs. (55)-(56),
# on the 6-DoF arm (urdf/arm_6dof.urdf, 6 revolute joints).
# q0 = [0, 20, 40, 0, 30, 0] deg, q_d = [25, 45, 65, -4, 34, 0] deg (joint angles, URDF order).
# Kp = -16 I, Kv = -8 I.
# Conditions: Kp = Kp^T < 0, Kv = Kv^T < 0 (64).
# The pole design (70) with w = 4 rad/s: every joint error obeys e'' + 8 e' + 16 e = 0.
#   planar_arm simulate --preset arm_6dof_computed_torque
#   ros2 run planar_arm_sim plant --ros-args --params-file <this file>
#   ros2 run planar_arm_sim controller --ros-args --params-file <this file>
# Kp, Kv: 6x6 row-major, on the joint-angle error phi = theta - theta_d (paper sign;
# in joint angles D = I, so U = the generalized forces).
/**/planar_arm_plant:   # any namespace (-r __ns:=/arm2)
  ros__parameters:
    urdf: package://planar_arm_sim/urdf/arm_6dof.urdf
    # joint angles, rad
    initial_positions: [0.0, 0.3490658503988659, 0.6981317007977318,
                        0.0, 0.5235987755982988, 0.0]
    initial_velocities: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # rad/s
    dt: 0.001   # s
    mode: lockstep
/**/planar_arm_controller:
  ros__parameters:
    urdf: package://planar_arm_sim/urdf/arm_6dof.urdf
    control_law: computed_torque
    kp: [-16.0, 0.0, 0.0, 0.0, 0.0, 0.0,
         0.0, -16.0, 0.0, 0.0, 0.0, 0.0,
         0.0, 0.0, -16.0, 0.0, 0.0, 0.0,
         0.0, 0.0, 0.0, -16.0, 0.0, 0.0,
         0.0, 0.0, 0.0, 0.0, -16.0, 0.0,
         0.0, 0.0, 0.0, 0.0, 0.0, -16.0]
    kv: [-8.0, 0.0, 0.0, 0.0, 0.0, 0.0,
         0.0, -8.0, 0.0, 0.0, 0.0, 0.0,
         0.0, 0.0, -8.0, 0.0, 0.0, 0.0,
         0.0, 0.0, 0.0, -8.0, 0.0, 0.0,
         0.0, 0.0, 0.0, 0.0, -8.0, 0.0,
         0.0, 0.0, 0.0, 0.0, 0.0, -8.0]
    # joint angles, rad
    q_desired: [0.4363323129985824, 0.7853981633974483, 1.1344640137963142,
                -0.06981317007977318, 0.5934119456780721, 0.0]
    enforce_conditions: true

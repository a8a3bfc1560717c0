# arm_6dof_pd_gravity: PD plus gravity compensation, eq. (11),
# on the 6-DoF arm (urdf/arm_6dof.urdf, 6 revolute joints).
# q0 = [0, 20, 40, 0, 30, 0] deg, q_d = [25, 45, 65, -4, 34, 0] deg (joint angles, URDF order).
# Kp = diag(-180, -180, -70, -24, -15, -8), Kv = diag(-50, -50, -20, -7, -4, -2).
# Conditions: Kp = Kp^T < 0, Kv = Kv^T < 0 (21).
# Per-joint gains sized to each joint's inertia (rotors included: joint6 holds 0.15 kg m2),
# near 7 rad/s and critically damped, stable sampled at 1 ms; efforts within every <limit>.
#   planar_arm simulate --preset arm_6dof_pd_gravity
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
    control_law: pd_gravity
    kp: [-180.0, 0.0, 0.0, 0.0, 0.0, 0.0,
         0.0, -180.0, 0.0, 0.0, 0.0, 0.0,
         0.0, 0.0, -70.0, 0.0, 0.0, 0.0,
         0.0, 0.0, 0.0, -24.0, 0.0, 0.0,
         0.0, 0.0, 0.0, 0.0, -15.0, 0.0,
         0.0, 0.0, 0.0, 0.0, 0.0, -8.0]
    kv: [-50.0, 0.0, 0.0, 0.0, 0.0, 0.0,
         0.0, -50.0, 0.0, 0.0, 0.0, 0.0,
         0.0, 0.0, -20.0, 0.0, 0.0, 0.0,
         0.0, 0.0, 0.0, -7.0, 0.0, 0.0,
         0.0, 0.0, 0.0, 0.0, -4.0, 0.0,
         0.0, 0.0, 0.0, 0.0, 0.0, -2.0]
    # joint angles, rad
    q_desired: [0.4363323129985824, 0.7853981633974483, 1.1344640137963142,
                -0.06981317007977318, 0.5934119456780721, 0.0]
    enforce_conditions: true

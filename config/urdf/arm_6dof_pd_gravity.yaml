# arm_6dof_pd_gravity: PD plus gravity compensation, eq. (11),
# on the 6-DoF arm (urdf/arm_6dof.urdf, 6 revolute joints).
# q0 = [0, 20, 40, 0, 30, 0] deg, q_d = [45, 50, 70, 20, 50, 0] deg (joint angles, URDF order).
# Kp = diag(-60, -60, -30, -4, -1, -0.2), Kv = diag(-24, -24, -9, -0.4, -0.07, -0.012).
# Conditions: Kp = Kp^T < 0, Kv = Kv^T < 0 (21).
# Per-joint gains sized to each joint's inertia, soft on the light wrist (joint6 holds
# 1.8e-4 kg m2), so the sampled loop is stable at 1 ms; efforts within every <limit>.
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
    kp: [-60.0, 0.0, 0.0, 0.0, 0.0, 0.0,
         0.0, -60.0, 0.0, 0.0, 0.0, 0.0,
         0.0, 0.0, -30.0, 0.0, 0.0, 0.0,
         0.0, 0.0, 0.0, -4.0, 0.0, 0.0,
         0.0, 0.0, 0.0, 0.0, -1.0, 0.0,
         0.0, 0.0, 0.0, 0.0, 0.0, -0.2]
    kv: [-24.0, 0.0, 0.0, 0.0, 0.0, 0.0,
         0.0, -24.0, 0.0, 0.0, 0.0, 0.0,
         0.0, 0.0, -9.0, 0.0, 0.0, 0.0,
         0.0, 0.0, 0.0, -0.4, 0.0, 0.0,
         0.0, 0.0, 0.0, 0.0, -0.07, 0.0,
         0.0, 0.0, 0.0, 0.0, 0.0, -0.012]
    # joint angles, rad
    q_desired: [0.7853981633974483, 0.8726646259971648, 1.2217304763960306,
                0.3490658503988659, 0.8726646259971648, 0.0]
    enforce_conditions: true

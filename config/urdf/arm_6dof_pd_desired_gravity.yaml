# arm_6dof_pd_desired_gravity: PD plus desired gravity compensation, eq. (22),
# on the 6-DoF arm (urdf/arm_6dof.urdf, 6 revolute joints).
# q0 = [0, 20, 40, 0, 30, 0] deg, q_d = [25, 45, 65, -4, 34, 0] deg (joint angles, URDF order).
# Kp = -66 I, Kv = diag(-22, -22, -12, -8, -6, -4).
# Conditions: Kp = Kp^T < -k_g I (54a), Kv = Kv^T < 0 (54b).
# lmax(Kp) = -66 < -k_g: the certified k_g of this arm is <= 61.81 (controllers/
# gravity_bound.py, joint angles, a full turn per joint), on every joint, the wrist too;
# with the rotors' inertia the wrist's loop at that stiffness is slow enough for 1 ms.
# Efforts within every <limit effort> (joint2 peaks near 30 %).
#   planar_arm simulate --preset arm_6dof_pd_desired_gravity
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
    control_law: pd_desired_gravity
    kp: [-66.0, 0.0, 0.0, 0.0, 0.0, 0.0,
         0.0, -66.0, 0.0, 0.0, 0.0, 0.0,
         0.0, 0.0, -66.0, 0.0, 0.0, 0.0,
         0.0, 0.0, 0.0, -66.0, 0.0, 0.0,
         0.0, 0.0, 0.0, 0.0, -66.0, 0.0,
         0.0, 0.0, 0.0, 0.0, 0.0, -66.0]
    kv: [-22.0, 0.0, 0.0, 0.0, 0.0, 0.0,
         0.0, -22.0, 0.0, 0.0, 0.0, 0.0,
         0.0, 0.0, -12.0, 0.0, 0.0, 0.0,
         0.0, 0.0, 0.0, -8.0, 0.0, 0.0,
         0.0, 0.0, 0.0, 0.0, -6.0, 0.0,
         0.0, 0.0, 0.0, 0.0, 0.0, -4.0]
    # joint angles, rad
    q_desired: [0.4363323129985824, 0.7853981633974483, 1.1344640137963142,
                -0.06981317007977318, 0.5934119456780721, 0.0]
    enforce_conditions: true

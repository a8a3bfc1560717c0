# arm_6dof_augmented_pd: augmented PD plus gravity compensation, eq. (71),
# on the 6-DoF arm (urdf/arm_6dof.urdf, 6 revolute joints).
# q0 = [0, 20, 40, 0, 30, 0] deg, q_d = [45, 50, 70, 20, 50, 0] deg (joint angles, URDF order).
# Kp = diag(-75, -75, -39, -3, -0.3, -0.06), Kv = diag(-25, -25, -13, -1, -0.1, -0.02).
# Conditions: Kp = Kp^T < 0 (100a), Kv = Kv^T < -k_c lmin(Kp)/lmax(Kp) I (100b).
# Omega = Kv^-1 Kp = 3 I. These gains BREAK eq. (100b), and so does every Kv this arm can
# run: (100b) needs lmax(Kv) < -k_c, and k_c (eq. 94, |q'| <= 1 rad/s) of this arm is
# >= 86.5 (reached at a configuration, controllers/coriolis_bound.py); with the wrist's
# M66 = 1.8e-4 kg m2 the held command is then unstable at every dt the plant accepts
# (|Kv66|/M66 dt > 2 for dt >= 1e-5 s). So enforce_conditions is off: the conditions are
# sufficient, not necessary, and this loop converges. Efforts within every <limit>.
#   planar_arm simulate --preset arm_6dof_augmented_pd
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
    control_law: augmented_pd
    kp: [-75.0, 0.0, 0.0, 0.0, 0.0, 0.0,
         0.0, -75.0, 0.0, 0.0, 0.0, 0.0,
         0.0, 0.0, -39.0, 0.0, 0.0, 0.0,
         0.0, 0.0, 0.0, -3.0, 0.0, 0.0,
         0.0, 0.0, 0.0, 0.0, -0.3, 0.0,
         0.0, 0.0, 0.0, 0.0, 0.0, -0.06]
    kv: [-25.0, 0.0, 0.0, 0.0, 0.0, 0.0,
         0.0, -25.0, 0.0, 0.0, 0.0, 0.0,
         0.0, 0.0, -13.0, 0.0, 0.0, 0.0,
         0.0, 0.0, 0.0, -1.0, 0.0, 0.0,
         0.0, 0.0, 0.0, 0.0, -0.1, 0.0,
         0.0, 0.0, 0.0, 0.0, 0.0, -0.02]
    # joint angles, rad
    q_desired: [0.7853981633974483, 0.8726646259971648, 1.2217304763960306,
                0.3490658503988659, 0.8726646259971648, 0.0]
    enforce_conditions: false

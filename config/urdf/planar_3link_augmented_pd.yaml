# planar_3link_augmented_pd: augmented PD plus gravity compensation, eq. (71),
# on the 3-link planar arm (urdf/planar_3link.urdf, 3 continuous joints).
# q0 = [30, 30, 0] deg, q_d = [-20, 60, 10] deg (joint angles, URDF order).
# Kp = -21 I, Kv = -7 I.
# Conditions: Kp = Kp^T < 0 (100a), Kv = Kv^T < -k_c lmin(Kp)/lmax(Kp) I (100b).
# lmax(Kv) = -7 < -k_c lmin(Kp)/lmax(Kp) = -k_c: the certified k_c (eq. 94, |q'| <= 1 rad/s,
# controllers/coriolis_bound.py) of this arm is <= 5.71. Omega = Kv^-1 Kp = 3 I.
#   planar_arm simulate --preset planar_3link_augmented_pd
#   ros2 run planar_arm_sim plant --ros-args --params-file <this file>
#   ros2 run planar_arm_sim controller --ros-args --params-file <this file>
# Kp, Kv: 3x3 row-major, on the joint-angle error phi = theta - theta_d (paper sign;
# in joint angles D = I, so U = the generalized forces).
/**/planar_arm_plant:   # any namespace (-r __ns:=/arm2)
  ros__parameters:
    urdf: package://planar_arm_sim/urdf/planar_3link.urdf
    # joint angles, rad
    initial_positions: [0.5235987755982988, 0.5235987755982988, 0.0]
    initial_velocities: [0.0, 0.0, 0.0]   # rad/s
    dt: 0.001   # s
    mode: lockstep
/**/planar_arm_controller:
  ros__parameters:
    urdf: package://planar_arm_sim/urdf/planar_3link.urdf
    control_law: augmented_pd
    kp: [-21.0, 0.0, 0.0,
         0.0, -21.0, 0.0,
         0.0, 0.0, -21.0]
    kv: [-7.0, 0.0, 0.0,
         0.0, -7.0, 0.0,
         0.0, 0.0, -7.0]
    # joint angles, rad
    q_desired: [-0.3490658503988659, 1.0471975511965976, 0.17453292519943295]
    enforce_conditions: true

# planar_3link_pd_desired_gravity: PD plus desired gravity compensation, eq. (22),
# on the 3-link planar arm (urdf/planar_3link.urdf, 3 continuous joints).
# q0 = [30, 30, 0] deg, q_d = [-20, 60, 10] deg (joint angles, URDF order).
# Kp = -32 I, Kv = diag(-13.5, -5.4, -1.3).
# Conditions: Kp = Kp^T < -k_g I (54a), Kv = Kv^T < 0 (54b).
# lmax(Kp) = -32 < -k_g: the certified k_g of this arm is <= 28.29 (controllers/
# gravity_bound.py, joint angles, a full turn per joint); Kv about critical per joint.
# Efforts within every <limit effort> (joint3 peaks near 6.2 of 8 N m).
#   planar_arm simulate --preset planar_3link_pd_desired_gravity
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
    control_law: pd_desired_gravity
    kp: [-32.0, 0.0, 0.0,
         0.0, -32.0, 0.0,
         0.0, 0.0, -32.0]
    kv: [-13.5, 0.0, 0.0,
         0.0, -5.4, 0.0,
         0.0, 0.0, -1.3]
    # joint angles, rad
    q_desired: [-0.3490658503988659, 1.0471975511965976, 0.17453292519943295]
    enforce_conditions: true

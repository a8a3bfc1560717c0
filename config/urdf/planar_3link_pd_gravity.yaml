# planar_3link_pd_gravity: PD plus gravity compensation, eq. (11),
# on the 3-link planar arm (urdf/planar_3link.urdf, 3 continuous joints).
# q0 = [30, 30, 0] deg, q_d = [-20, 60, 10] deg (joint angles, URDF order).
# Kp = diag(-35, -20, -4), Kv = diag(-15, -4, -0.4).
# Conditions: Kp = Kp^T < 0, Kv = Kv^T < 0 (21).
# Per-joint gains sized to each joint's inertia; efforts within every <limit effort>.
#   planar_arm simulate --preset planar_3link_pd_gravity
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
    control_law: pd_gravity
    kp: [-35.0, 0.0, 0.0,
         0.0, -20.0, 0.0,
         0.0, 0.0, -4.0]
    kv: [-15.0, 0.0, 0.0,
         0.0, -4.0, 0.0,
         0.0, 0.0, -0.4]
    # joint angles, rad
    q_desired: [-0.3490658503988659, 1.0471975511965976, 0.17453292519943295]
    enforce_conditions: true

# arm_6dof_augmented_pd: augmented PD plus gravity compensation, eq. (71),
# on the 6-DoF arm (urdf/arm_6dof.urdf, 6 revolute joints).
# q0 = [0, 20, 40, 0, 30, 0] deg, q_d = [25, 45, 65, -4, 34, 0] deg (joint angles, URDF order).
# Kp = -280 I, Kv = -112 I.
# Conditions: Kp = Kp^T < 0 (100a), Kv = Kv^T < -k_c lmin(Kp)/lmax(Kp) I (100b).
# lmax(Kv) = -112 < -k_c lmin(Kp)/lmax(Kp) = -k_c: the certified k_c (eq. 94, |q'| <= 1 rad/s,
# controllers/coriolis_bound.py) of this arm is <= 105.84. Omega = Kv^-1 Kp = 2.5 I.
# The error's fast part s = phi' + Omega phi obeys M s' = Kv s, at up to 112 / lmin(M) =
# 112 / 0.084 1/s (the wrist with its rotors' inertia): 1.3 < 2 per 1 ms step, stable in
# every pose. Omega sets the speed, so Kp = Omega Kv is stiff on every joint: the wrist moves
# by 4 deg (joint4, joint5) to keep within <limit effort> (joint1 peaks near 81 %, joint4
# near 77 %).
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
    kp: [-280.0, 0.0, 0.0, 0.0, 0.0, 0.0,
         0.0, -280.0, 0.0, 0.0, 0.0, 0.0,
         0.0, 0.0, -280.0, 0.0, 0.0, 0.0,
         0.0, 0.0, 0.0, -280.0, 0.0, 0.0,
         0.0, 0.0, 0.0, 0.0, -280.0, 0.0,
         0.0, 0.0, 0.0, 0.0, 0.0, -280.0]
    kv: [-112.0, 0.0, 0.0, 0.0, 0.0, 0.0,
         0.0, -112.0, 0.0, 0.0, 0.0, 0.0,
         0.0, 0.0, -112.0, 0.0, 0.0, 0.0,
         0.0, 0.0, 0.0, -112.0, 0.0, 0.0,
         0.0, 0.0, 0.0, 0.0, -112.0, 0.0,
         0.0, 0.0, 0.0, 0.0, 0.0, -112.0]
    # joint angles, rad
    q_desired: [0.4363323129985824, 0.7853981633974483, 1.1344640137963142,
                -0.06981317007977318, 0.5934119456780721, 0.0]
    enforce_conditions: true

# Table 1 of the paper: the arm's parameters, for both nodes (the `/**` key matches any node).
#   ros2 run planar_arm_sim plant --ros-args --params-file config/arm.yaml
# l2 only sets the drawing and the forward kinematics; it does not enter the dynamics.
/**:
  ros__parameters:
    model:
      m1: 2.0     # kg, mass of link 1
      a1: 0.375   # m, joint 1 -> CoM of link 1
      m2: 1.0     # kg, mass of link 2
      a2: 0.25    # m, joint 2 -> CoM of link 2
      l1: 0.5     # m, length of link 1
      I1: 0.02    # kg m^2, inertia of link 1 about its CoM
      l2: 0.4     # m, length of link 2
      I2: 0.01    # kg m^2, inertia of link 2 about its CoM
      g: 9.81     # m/s^2

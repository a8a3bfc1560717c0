<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>planar_arm_sim</name>
  <version>0.1.0</version>
  <description>
    A planar two-link arm simulated as ROS 2 nodes, controlled with the four nonlinear set-point
    laws (PD + gravity, PD + desired gravity, computed torque, augmented PD) of "Comparison Between
    Some Nonlinear Controllers for the Position Control of Lagrangian-type Robotic Systems", with
    run-time gain changes refused when they break the paper's stability and uniqueness conditions.
  </description>
  <maintainer email="maintainers@planar-arm-sim.invalid">planar_arm_sim maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

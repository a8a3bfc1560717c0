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
  <!-- A real maintainer address is not possible here (the project has no public contact):
       the reserved .invalid domain says so instead of an invented address. Replace both
       fields when the package gets a maintainer. -->
  <maintainer email="maintainers@planar-arm-sim.invalid">planar_arm_sim maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- The nodes (plant, controller, recorder) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- The math, the figures (analyze, reproduce, sweep) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- The recorder (rosbag2 writer) and planar_arm analyze (reader). rosbags has no
       distribution package: rosdep's key for it installs it with pip. -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- planar_arm analyze's check of MCAP bags and planar_arm reindex also need the mcap pip
       package (requirements.txt, setup.py). rosdep has no key for it: pip install mcap -->
  <!-- the progress line of planar_arm reproduce, sweep and bench -->
  <exec_depend>python3-tqdm</exec_depend>
  <!-- launch/arm.launch.py; rviz:=true starts robot_state_publisher and rviz2 -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rviz2</exec_depend>

  <!-- `colcon test` runs test/ with pytest (the same suite as `make test`) -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-flake8</test_depend>
  <test_depend>python3-flake8-quotes</test_depend>
  <test_depend>python3-flake8-docstrings</test_depend>
  <!-- an independent rigid-body library, to check the URDF against the model -->
  <test_depend>pinocchio</test_depend>
  <!-- test/test_recorder.py also reads the bags with the mcap-ros2-support pip package
       (requirements-dev.txt; no rosdep key) -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

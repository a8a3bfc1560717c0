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
  <!-- planar_arm analyze's check of MCAP bags and planar_arm reindex read MCAP files with the
       mcap package. It has no rosdep key; the key of its ROS 2 decoder installs it (with pip) -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- the progress line of planar_arm reproduce, sweep and bench -->
  <exec_depend>python3-tqdm</exec_depend>
  <!-- a serial arm's dynamics from its URDF (planar_arm_sim/arm/urdf_model.py); the tests
       also check the URDF against the model with it -->
  <exec_depend>pinocchio</exec_depend>
  <!-- launch/arm.launch.py; rviz:=true starts robot_state_publisher and rviz2 -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rviz2</exec_depend>

  <!-- `colcon test` runs test/ with pytest (the same suite as `make test`): on pytest-xdist
       workers with pytest-timeout's deadlock guard (pytest.ini), the linters, colcon -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-flake8</test_depend>
  <test_depend>python3-flake8-quotes</test_depend>
  <test_depend>python3-flake8-docstrings</test_depend>
  <test_depend>pydocstyle</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>
  <test_depend>python3-pil</test_depend>
  <!-- The tests also read the bags with mcap-ros2-support (an exec_depend above).
       dask.distributed (the scheduler option of planar_arm sweep) has no rosdep key:
       test/test_sweep.py skips its test, with the reason, when it is absent. -->
  <!-- ROS's Python URDF parser: a second reader of the URDF (test/test_urdf.py) -->
  <test_depend>urdfdom_py</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>soft_gripper</name>
  <version>0.1.0</version>
  <description>
    Simulation, static pose prediction and PID control of a two-finger soft gripper
    holding a planar object, as ROS 2 nodes and a command-line tool.
  </description>
  <maintainer email="maintainers@soft-gripper.dev">soft_gripper maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- run dependencies, one rosdep key each; test/test_package_xml.py checks that
       they cover every third-party module the nodes import -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <!-- launch/*.launch.py: ros2 launch, the robot description, the RViz view -->
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rviz2</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- pip-only (no rosdep key), Python modules rosbags, ruamel and canopen: bag_recorder and the
       `soft-gripper bag` commands write and read rosbag2 MCAP with the first two
       (pip install rosbags, which brings ruamel.yaml); cia402_driver needs canopen -->
  <!-- cia402_driver: python-can and pyserial have rosdep keys; canopen has none
       (pip-only: pip install canopen, or the setup.py extra 'can') -->
  <exec_depend>python3-can</exec_depend>
  <!-- pip-only (no rosdep key), Python modules mcap: soft-gripper identify reads a bag cut
       short (no MCAP summary) to its last complete chunk with it (the setup.py extra 'bags') -->
  <!-- pip-only (no rosdep key), Python modules distributed and dask: optional, soft-gripper sweep with a
       Dask scheduler only (the setup.py extra 'cluster', dask[distributed]) -->
  <exec_depend>python3-serial</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <!-- the generator tools/gen_dynamics.py and test/test_generated.py need sympy -->
  <test_depend>python3-sympy</test_depend>
  <!-- yourdfpy (test/test_urdf.py): pip-only, no rosdep key; the test extra of setup.py -->
  <!-- pip-only, optional, benchmark only: mujoco (setup.py extra "peers", the peer of
       bench/work_precision.py); no rosdep key, not needed to build, run or test -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

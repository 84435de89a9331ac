<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>lowthrust_ros</name>
  <version>0.1.0</version>
  <description>
    Optimal many-revolution low-thrust orbit transfers (Petukhov 2019 indirect method:
    modified equinoctial elements, auxiliary longitude, continuation) as a ROS 2 node,
    with the pure-Python optimiser library lowthrust_core.
  </description>
  <maintainer email="dev@lowthrust.invalid">lowthrust developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>lowthrust_interfaces</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- heyoka.py (the Taylor integrator), ccsds-ndm-py (CCSDS files) and pyerfa (the
       certificate's ephemerides) have no rosdep key: install them with pip (README.md,
       "In a ROS 2 workspace"). -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

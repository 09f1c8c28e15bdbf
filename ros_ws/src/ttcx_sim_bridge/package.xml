<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ttcx_sim_bridge</name>
  <version>0.1.0</version>
  <description>TTC-X simulator bridge: the SUMO digital twin (scenarios, demand, simulated cameras, rendered frames), the bridge node and the run monitor.</description>
  <maintainer email="ttcx-dev@ttcx.org">TTC-X developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>ttcx_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ttcx_core</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <!-- eclipse-sumo / libsumo, OpenCV (PyPI; requirements/stack.txt): the twin and its frames -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>findshape_ros</name>
  <version>0.1.0</version>
  <description>The FindShape Fleet ROS 2 suite on top of the three libraries: the topic table, message layouts, typed parameters, the node runner, the sim, language, policy and collect nodes, the bag recorder and the command-line tools.</description>
  <maintainer email="maintainers@findshape.invalid">FindShape Fleet maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>findshape_sim</exec_depend>
  <exec_depend>findshape_language</exec_depend>
  <exec_depend>findshape_policy</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <!-- the collect node only (the action and the typed status) -->
  <exec_depend>findshape_interfaces</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

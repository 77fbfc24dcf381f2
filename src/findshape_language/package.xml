<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>findshape_language</name>
  <version>0.1.0</version>
  <description>Instruction grammar, text encoder and the gating module that conditions the FindShape policy; the language node.</description>
  <maintainer email="maintainers@findshape.invalid">FindShape Fleet maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>findshape_sim</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>findshape_language</name>
  <version>0.1.0</version>
  <description>The FindShape reader (instruction text -> a task or a refusal), its text encoder and the gating modules that condition the policy (no ROS: the language node is in findshape_ros).</description>
  <maintainer email="maintainers@findshape.invalid">FindShape Fleet maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>findshape_sim</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

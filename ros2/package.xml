<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- The ROS 2 package of the viden runner node (viden.deploy.ros2): docs/deploy.md says how to build and run it.
     The node's code is the viden Python package, installed with pip into the Python that runs ROS 2; onnxruntime
     comes with it (it has no rosdep key). -->
<package format="3">
  <name>viden_ros</name>
  <version>0.1.0</version>
  <description>
    ViDEN navigation policy runner: depth, person detections and odometry in; a planned path and velocity
    commands out (an exported ONNX or TorchScript artifact of a viden checkpoint).
  </description>
  <maintainer email="maintainers@viden.invalid">the viden authors</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>vision_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-opencv</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

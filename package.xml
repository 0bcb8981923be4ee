<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>softleg</name>
  <version>0.1.0</version>
  <description>
    Eigenmanifold control of a 2-DoF articulated soft leg: Galerkin embedding of the swing
    nonlinear normal mode, PD stabilization onto it, bang-bang energy injection, a joint-space
    simulator, MCAP recording and bag analysis.
  </description>
  <maintainer email="softleg@example.com">softleg developers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS packages the nodes import (rclpy, the message types they publish and subscribe). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>

  <!-- Python libraries with a rosdep key (rosdistro's python.yaml). The controller needs the
       first three only; matplotlib and pillow draw the figures and animations. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>

  <!-- Optional libraries without a rosdep key that we know of, installed with pip (the extras of
       setup.py, imported only where used, with an error naming the extra when missing):
         numba         softleg[fast] / softleg[sim]  compiled control step, native engine
         mujoco        softleg[sim]       the quadruped and the mujoco engine
         rosbags, mcap softleg[analysis]  bag writing (recorder, experiment) and reading
         dask, distributed softleg[sweep] softleg-sweep's scheduler
         foxglove-sdk  softleg[live]      the Foxglove live view
       (Debian ships python3-numba and python3-dask, but rosdistro's python.yaml has no key
       for them that we could rely on; rosbags, mcap, mujoco and foxglove-sdk are on PyPI
       only.) tf2_msgs/TFMessage is written by rosbags' typestore, not through rclpy. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

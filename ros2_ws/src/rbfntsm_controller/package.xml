<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rbfntsm_controller</name>
  <version>0.1.0</version>
  <description>
    Model-free adaptive RBFNN-HOMS nonsingular terminal sliding-mode torque
    controller for n-DOF arms (after Rezoug et al.), with the reference,
    recorder, trajectory and bag tools around it. Independent of any plant:
    it must not depend on arm_sim.
  </description>
  <maintainer email="rbfntsm@example.org">rbfntsm maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- interface packages: rbfntsm_msgs from this workspace; control_msgs from
       rosdep (ros-jazzy-control-msgs) on a native install, or the vendored subset
       in interfaces/ that scripts/setup.sh builds as an underlay on the pip one -->
  <!-- laws/_libm.c: the Python headers (gcc comes with build-essential) -->
  <build_depend>python3-dev</build_depend>
  <depend>rbfntsm_msgs</depend>
  <depend>control_msgs</depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- pip key after rosdistro's python.yaml convention (python3-<name>-pip);
       not in the upstream rosdep database yet, so `rosdep install` needs a
       local rosdep source for it. Here requirements.txt installs it. -->
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

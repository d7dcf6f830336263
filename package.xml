<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ros_difftransfer</name>
  <version>0.1.0</version>
  <description>Diff-Transfer: transfer a robot manipulation skill to a new object pose by differentiable physics (MuJoCo MJX), as ROS 2 nodes for simulation, transfer optimisation and Q-network path planning.</description>
  <maintainer email="maintainers@example.com">ros_difftransfer maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>difftransfer_interfaces</exec_depend>
  <!-- Python dependencies without rosdep keys everywhere (mujoco, mujoco-mjx, jax, optax, torch,
       rosbags, mcap) are pinned in pyproject.toml: pip install them into the Python that runs the nodes. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

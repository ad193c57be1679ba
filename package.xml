<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>scrpe_ros</name>
  <version>0.1.0</version>
  <description>
    Symbolic robot pose-error models (SCRPE, Vira, Gill and Tunstel 1990) derived with
    SymPy, cached, and used online to correct end-effector poses, offline on rosbags,
    and for calibration, compensation and sensitivity studies.
  </description>
  <maintainer email="scrpe-ros@users.noreply.github.com">scrpe_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <url type="website">https://github.com/scrpe-ros/scrpe_ros</url>
  <url type="repository">https://github.com/scrpe-ros/scrpe_ros</url>
  <url type="bugtracker">https://github.com/scrpe-ros/scrpe_ros/issues</url>

  <author>scrpe_ros developers</author>

  <!-- ROS packages the code imports (scrpe_ros/ros/, the message types it encodes). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>xacro</exec_depend>
  <!-- launch/scrpe.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- Python packages (rosdep keys; versions are pinned in requirements.txt, not here).
       Three have no rosdep key and are pip installed (docs/development.md, "Using the
       package in a colcon workspace"; pyproject.toml names them): symengine (the
       derivation), mcap (reading a truncated mcap bag) and backports.zstd (zstd bag
       compression before Python 3.14; rosbags brings it). Optional, without a rosdep key
       either: distributed (dask.distributed, the extra scrpe_ros[cluster], which runs
       many bags of `scrpe bag` on a Dask cluster; pip install distributed). -->
  <exec_depend>python3-sympy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>pinocchio</test_depend>
  <test_depend>python3-scipy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

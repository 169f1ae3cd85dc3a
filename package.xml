<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hoigpt_ros</name>
  <version>0.1.0</version>
  <description>Language-driven 3D hand-object interaction generation (HOIGPT), captioning and completion, retargeted to dexterous robot hands and verified in MuJoCo, as ROS 2 actions and services.</description>
  <maintainer email="maintainers@hoigpt-ros.invalid">HOIGPT-ROS maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS: what hoigpt_ros/ and launch/ import -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>unique_identifier_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>hoigpt_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>shape_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- Python, system packages -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-imageio</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-trimesh</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <!-- Python, pip only (scripts/setup.sh installs them from requirements.txt with the
       versions of constraints.txt) -->
  <exec_depend>python3-torch-pip</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>
  <exec_depend>python3-onnxruntime-pip</exec_depend>
  <exec_depend>python3-safetensors-pip</exec_depend>
  <exec_depend>python3-transformers-pip</exec_depend>
  <exec_depend>python3-sentencepiece-pip</exec_depend>
  <exec_depend>python3-dex-retargeting-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>launch_testing</test_depend>
  <test_depend>launch_testing_ros</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

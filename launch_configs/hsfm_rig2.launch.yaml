# ROS 2 YAML launch file: the hsfm node with rig2.yaml. hsfm is a cargo binary, not a colcon
# package, so this starts it as an executable (on PATH, e.g. after `cargo install --path .`);
# run from the repository root, or make the params path absolute:
#   ros2 launch launch_configs/hsfm_rig2.launch.yaml
launch:
  - arg:
      name: params_file
      default: launch_configs/rig2.yaml
  - arg:
      name: namespace
      default: /
  - executable:
      cmd: hsfm node --ros-args --params-file $(var params_file) -r __ns:=$(var namespace)
      name: hsfm
      output: screen

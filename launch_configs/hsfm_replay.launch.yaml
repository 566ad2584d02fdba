# ROS 2 YAML launch file: the hsfm node with replay.yaml, and `hsfm feed` playing a bag's inputs
# into it over DDS at real time. hsfm is a cargo binary, not a colcon package, so both are
# started as executables (hsfm on PATH, e.g. after `cargo install --path .`); run from the
# repository root, or make the paths absolute:
#   ros2 launch launch_configs/hsfm_replay.launch.yaml bag:=in.mcap
launch:
  - arg:
      name: params_file
      default: launch_configs/replay.yaml
  - arg:
      name: bag
      default: in.mcap
  - arg:
      name: rate
      default: "1.0"
  - executable:
      cmd: hsfm node --ros-args --params-file $(var params_file)
      name: hsfm
      output: screen
  - executable:
      cmd: hsfm feed $(var bag) --transport dds --rate $(var rate)
      name: hsfm_feed
      output: screen

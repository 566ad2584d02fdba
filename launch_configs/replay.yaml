# hsfm node parameters for a rig played from a bag with `hsfm feed IN.mcap --transport dds`
# (the simulator's camera ids cam0..cam3). The feeder publishes every input of a timestamp
# within a millisecond, but a replayed stream can be slower than the rig was: the camera timeout
# is generous, and the outputs are reliable so a recorder gets every timestamp.
# The `/**` wildcard applies to whatever the node is called (-r __node:=...).
#   hsfm node --ros-args --params-file launch_configs/replay.yaml
#   hsfm feed IN.mcap --transport dds
/**:
  ros__parameters:
    cameras: [cam0, cam1, cam2, cam3]
    world_frame: hsfm_world
    solver:
      mode: fast
    sync:
      policy: exact
      camera_timeout_s: 0.5
      pointmap_timeout_s: 10.0
      pointmap_hold_s: 0.1
      queue_size: 16
    qos:
      inputs: sensor_data
      pointmaps: reliable
      outputs: reliable

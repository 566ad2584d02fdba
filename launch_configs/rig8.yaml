# hsfm node parameters for an eight-camera rig (the simulator's `rig8` preset: cam0..cam7, six
# people). More cameras mean more pointmap pairs (56 directed) and a larger cloud: decimate it
# more, and give the pointmap group longer to complete.
#   hsfm node --ros-args --params-file launch_configs/rig8.yaml
hsfm:
  ros__parameters:
    cameras: [cam0, cam1, cam2, cam3, cam4, cam5, cam6, cam7]
    world_frame: hsfm_world
    solver:
      mode: fast
      retire_after: 30
    sync:
      policy: exact
      camera_timeout_s: 0.1
      pointmap_timeout_s: 20.0
      pointmap_hold_s: 0.1
      queue_size: 16
    qos:
      inputs: sensor_data
      pointmaps: reliable
      outputs: reliable
    publish:
      tf: true
      cloud: true
      meshes: true
    cloud:
      stride: 4
      min_confidence: 3.0
    mesh:
      cell_m: 0.05

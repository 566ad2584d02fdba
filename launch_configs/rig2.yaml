# hsfm node parameters for a two-camera rig (the simulator's `rig2` preset: cam0, cam1).
# Two views give the least redundancy: wait a little longer for a late camera.
#   hsfm node --ros-args --params-file launch_configs/rig2.yaml
hsfm:
  ros__parameters:
    cameras: [cam0, cam1]
    world_frame: hsfm_world
    solver:
      mode: fast
      retire_after: 30
    sync:
      policy: exact
      camera_timeout_s: 0.15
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
      stride: 2
      min_confidence: 3.0
    mesh:
      cell_m: 0.04

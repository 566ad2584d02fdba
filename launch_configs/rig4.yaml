# hsfm node parameters for a four-camera rig (the simulator's `rig4` preset: cameras cam0..cam3,
# 30 Hz keypoints, pointmaps every few seconds). Start with
#   hsfm node --ros-args --params-file launch_configs/rig4.yaml
# Every parameter and its allowed values: launch_configs/README.md.
hsfm:
  ros__parameters:
    cameras: [cam0, cam1, cam2, cam3]
    world_frame: hsfm_world
    body_model: ""            # empty: the built-in open body; else an SMPL-X-layout .npz
    topics:
      keypoints: "{camera}/keypoints"
      image: "{camera}/image"
      pointmaps: "{camera}/pointmaps"
      output_prefix: hsfm
    solver:
      mode: fast
      retire_after: 30
      keypoints_iterations: 10
    sync:
      policy: exact           # the rig is hardware-triggered: every camera stamps the same exposure
      slop_s: 0.005
      camera_timeout_s: 0.1   # three frames at 30 Hz
      pointmap_timeout_s: 10.0
      pointmap_hold_s: 0.1
      queue_size: 16
      require_images: false
    pointmaps:
      transport: dds
    iceoryx2:                 # used with pointmaps.transport: iceoryx2 (same host)
      pointmaps_service: "hsfm/{camera}/pointmaps"
      images_service: "hsfm/{camera}/image"
      images: true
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
    limits:
      max_message_bytes: 67108864   # 64 MiB; larger inputs are refused (oversized)
    diagnostics:
      period_s: 1.0

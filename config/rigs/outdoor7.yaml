# Rig "outdoor7": seven colour VGA cameras in a ring, outdoors (snow, changing daylight).
#
# Format (constrained_mocap_ros/camera/rig.py documents it in full):
#   world_frame        REP 103 world frame (metres, z up). The athlete stands on the ground plane
#                      z = 0 near the origin (x forward, y left).
#   defaults           fields used by every camera that does not set them.
#   cameras[i].name    ROS name token: topics /<name>/image_raw, /<name>/camera_info; frame <name>_optical.
#   intrinsics         inline here: {fx, fy, cx, cy (px, OpenCV pixel convention), distortion_model, d}
#                      (or `calibration_url:` a camera_calibration_parsers YAML).
#   camera2world       pose of the optical frame (z forward, x right, y down) in the world, one of
#                        {position: [x, y, z], look_at: [x, y, z], up: [0, 0, 1]}   (up optional)
#                        {translation: [x, y, z], rotation_xyzw: [qx, qy, qz, qw]}
#                        {matrix: 4x4 rows}
#
# Geometry: a ring of radius 3.8-4.2 m, azimuths 10 + k * 51.4 deg (k = 0..6), heights 1.2-2.2 m, all
# looking at (0, 0, 0.9). VGA 640x480 at 100 fps, ~70 x 55 deg field of view, mild plumb_bob
# distortion. Every camera sees the whole box |x| <= 0.9, |y| <= 0.5, 0 <= z <= 2.5 m (room for jumps).
name: outdoor7
world_frame: world
description: seven colour VGA cameras in a ring, outdoors, 100 fps
defaults:
  width: 640
  height: 480
  rate_hz: 100.0
cameras:
  - name: cam0    # azimuth 10.0 deg, radius 4.0 m
    intrinsics: {fx: 458.6, fy: 458.2, cx: 320.8, cy: 239.1, distortion_model: plumb_bob, d: [-0.082, 0.051, 0.0003, -0.0002, -0.006]}
    camera2world: {position: [3.939, 0.695, 1.2], look_at: [0.0, 0.0, 0.9]}
  - name: cam1    # azimuth 61.4 deg, radius 4.2 m
    intrinsics: {fx: 462.9, fy: 463.4, cx: 318.4, cy: 241.7, distortion_model: plumb_bob, d: [-0.091, 0.058, -0.0004, 0.0003, -0.007]}
    camera2world: {position: [2.011, 3.688, 1.7], look_at: [0.0, 0.0, 0.9]}
  - name: cam2    # azimuth 112.9 deg, radius 3.9 m
    intrinsics: {fx: 456.7, fy: 456.2, cx: 321.9, cy: 237.6, distortion_model: plumb_bob, d: [-0.076, 0.047, 0.0002, 0.0004, -0.004]}
    camera2world: {position: [-1.518, 3.593, 2.2], look_at: [0.0, 0.0, 0.9]}
  - name: cam3    # azimuth 164.3 deg, radius 4.1 m
    intrinsics: {fx: 460.8, fy: 461.4, cx: 319.1, cy: 240.3, distortion_model: plumb_bob, d: [-0.088, 0.055, -0.0002, -0.0003, -0.006]}
    camera2world: {position: [-3.947, 1.109, 1.5], look_at: [0.0, 0.0, 0.9]}
  - name: cam4    # azimuth 215.7 deg, radius 3.8 m
    intrinsics: {fx: 454.2, fy: 453.7, cx: 322.6, cy: 238.8, distortion_model: plumb_bob, d: [-0.079, 0.049, 0.0005, 0.0001, -0.005]}
    camera2world: {position: [-3.086, -2.217, 1.9], look_at: [0.0, 0.0, 0.9]}
  - name: cam5    # azimuth 267.1 deg, radius 4.0 m
    intrinsics: {fx: 465.1, fy: 465.6, cx: 317.5, cy: 242.2, distortion_model: plumb_bob, d: [-0.094, 0.062, -0.0003, 0.0002, -0.008]}
    camera2world: {position: [-0.202, -3.995, 1.35], look_at: [0.0, 0.0, 0.9]}
  - name: cam6    # azimuth 318.6 deg, radius 4.15 m
    intrinsics: {fx: 458.0, fy: 458.5, cx: 320.2, cy: 239.9, distortion_model: plumb_bob, d: [-0.085, 0.053, 0.0004, -0.0004, -0.006]}
    camera2world: {position: [3.113, -2.744, 2.05], look_at: [0.0, 0.0, 0.9]}

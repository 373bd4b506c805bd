# Rig "lab4": four cameras around a static fitness bike, indoors (cluttered lab background).
#
# Format (constrained_mocap_ros/camera/rig.py documents it in full):
#   world_frame        REP 103 world frame (metres, z up). The bike stands on the ground plane z = 0,
#                      centred at the origin, facing +x (x forward, y left); rider ~1.0-1.9 m high.
#   defaults           fields used by every camera that does not set them.
#   cameras[i].name    ROS name token: topics /<name>/image_raw, /<name>/camera_info; frame <name>_optical.
#   intrinsics         either `intrinsics: {fx, fy, cx, cy, distortion_model, d}` inline (px, OpenCV
#                      pixel convention) or `calibration_url:` a camera_calibration_parsers YAML
#                      (file://, package://, or a path relative to this file). Here: calibration files.
#   camera2world       pose of the optical frame (z forward, x right, y down) in the world, one of
#                        {position: [x, y, z], look_at: [x, y, z], up: [0, 0, 1]}   (up optional)
#                        {translation: [x, y, z], rotation_xyzw: [qx, qy, qz, qw]}
#                        {matrix: 4x4 rows}
#
# Geometry: cameras 3.0-3.2 m from the bike at azimuths 35/125/215/305 deg (roughly 90 deg apart, so each
# side of the bike is seen by two cameras from the front and rear diagonals), 1.45-1.60 m high, all
# looking at (0, 0, 1.0). VGA 640x480 at 100 fps, ~69 x 55 deg field of view, mild plumb_bob
# distortion. Every camera sees the whole box |x| <= 0.95, |y| <= 0.35, 0 <= z <= 1.95 m (bike + rider).
name: lab4
world_frame: world
description: four VGA cameras around a static fitness bike, indoors, 100 fps
defaults:
  width: 640
  height: 480
  rate_hz: 100.0
cameras:
  - name: cam0
    calibration_url: package://constrained_mocap_ros/config/cameras/lab4_cam0.yaml
    camera2world: {position: [2.457, 1.721, 1.55], look_at: [0.0, 0.0, 1.0]}    # azimuth 35 deg, 3.0 m
  - name: cam1
    calibration_url: package://constrained_mocap_ros/config/cameras/lab4_cam1.yaml
    camera2world: {position: [-1.778, 2.539, 1.45], look_at: [0.0, 0.0, 1.0]}   # azimuth 125 deg, 3.1 m
  - name: cam2
    calibration_url: package://constrained_mocap_ros/config/cameras/lab4_cam2.yaml
    camera2world: {position: [-2.457, -1.721, 1.60], look_at: [0.0, 0.0, 1.0]}  # azimuth 215 deg, 3.0 m
  - name: cam3
    calibration_url: package://constrained_mocap_ros/config/cameras/lab4_cam3.yaml
    camera2world: {position: [1.835, -2.621, 1.50], look_at: [0.0, 0.0, 1.0]}   # azimuth 305 deg, 3.2 m

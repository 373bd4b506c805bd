# human: an adult athlete (1.75 m), the body every sports model extends (include: human.yaml).
#
# Model file format (full reference: constrained_mocap_ros/model/loader.py). Metres and radians.
# The reference configuration (all joint angles 0, identity root motion) is written in world-like
# axes: x forward (the athlete faces +x), y left, z up, soles on z = 0. Keys:
#   name, description                  strings (name defaults to the file stem)
#   include: FILE | extends: NAME      base model to extend; list entries below are merged by name
#                                      (same name: the given fields replace the base's), remove:
#                                      {segments|joints|constraints|world_objects: [names]} deletes
#   segments: [{name, parent (null = the root), origin?, color? [r, g, b] 0-255, gear? bool,
#               shapes? [...]}]        in any order; shapes are
#       {type: capsule, p0, p1, radius} | {type: ellipsoid, center, radii, rpy?}
#       | {type: box, center, size, rpy?} | {type: mesh, file: x.obj|x.stl, scale?, rpy?, offset?, convex?}
#   joints: [{name, segment, axis (unit), point, limits [lo, hi]}]
#                                      revolute; a segment's joints apply in the listed order
#                                      (parent side first); JointState order = this list's order
#   initial_pose: {root: {position, rpy}, joints: {name: angle}}
#   constraints: [{name, type: point_point | point_world, weight?, enabled?,
#                  pairs: [{segment_a, point_a, segment_b, point_b}]   (point_point)
#                  points: [{segment, point, world}]}]                  (point_world)
#                                      reserved, not yet supported: point_plane, point_circle,
#                                      fixed_distance
#   world_objects: [{name, color, shapes}]   static gear in world coordinates (rendered only)
#   keypoints: [{name, segment, offset?}]    detector keypoints on segments (see the end of this file)
# rpy = roll, pitch, yaw about the fixed x, y, z axes: R = Rz(yaw) Ry(pitch) Rx(roll).
#
# This body: pelvis (root, free 6-DOF), torso on a 3-DOF lumbar joint, head on a 3-DOF neck;
# 3-DOF shoulders and hips, 1-DOF elbows and knees, 2-DOF wrists and ankles: 30 joint DOF.
# Reference pose: standing upright, arms hanging 10 degrees abducted, palms facing backwards.
# Left and right joints are mirror images: the same angle moves both sides the same way.
# Colours: shirt (torso, upper arms), trousers, skin (head, forearms, hands), shoes; the right
# side is a little darker than the left.

name: human
description: Adult athlete, 1.75 m; 15 segments, 30 joint DOF; reference pose upright, arms hanging.

segments:
  - name: pelvis    # root; its frame sits between the hips
    parent: null
    origin: [0.0, 0.0, 0.95]
    color: [42, 58, 116]
    shapes:
      - {type: ellipsoid, center: [0.0, 0.0, 0.95], radii: [0.11, 0.165, 0.1]}
  - name: torso
    parent: pelvis
    color: [190, 56, 52]
    shapes:
      - {type: ellipsoid, center: [0.0, 0.0, 1.13], radii: [0.105, 0.145, 0.12]}
      - {type: ellipsoid, center: [0.0, 0.0, 1.32], radii: [0.115, 0.175, 0.15]}
  - name: head
    parent: torso
    color: [222, 178, 146]
    shapes:
      - {type: capsule, p0: [-0.01, 0.0, 1.48], p1: [-0.01, 0.0, 1.54], radius: 0.05}
      - {type: ellipsoid, center: [0.01, 0.0, 1.635], radii: [0.1, 0.08, 0.115]}
  - name: upperarm_l
    parent: torso
    color: [200, 60, 50]
    shapes:
      - {type: capsule, p0: [0.0, 0.1917365, 1.4101519], p1: [0.0, 0.2420945, 1.1245577], radius: 0.045}
  - name: forearm_l
    parent: upperarm_l
    color: [228, 184, 152]
    shapes:
      - {type: capsule, p0: [0.0, 0.2420945, 1.1245577], p1: [0.0, 0.2846383, 0.8832798], radius: 0.036}
  - name: hand_l
    parent: forearm_l
    color: [228, 184, 152]
    shapes:
      - {type: ellipsoid, center: [0.0, 0.3020031, 0.784799], radii: [0.02, 0.045, 0.09], rpy: [0.174532925, 0.0, 0.0]}
  - name: thigh_l
    parent: pelvis
    color: [48, 66, 128]
    shapes:
      - {type: capsule, p0: [0.0, 0.09, 0.84], p1: [0.0, 0.09, 0.55], radius: 0.068}
  - name: shank_l
    parent: thigh_l
    color: [48, 66, 128]
    shapes:
      - {type: capsule, p0: [0.0, 0.09, 0.46], p1: [0.0, 0.09, 0.13], radius: 0.05}
  - name: foot_l
    parent: shank_l
    color: [70, 70, 78]
    shapes:
      - {type: box, center: [0.055, 0.09, 0.04], size: [0.27, 0.1, 0.08]}
  - name: upperarm_r
    parent: torso
    color: [176, 52, 58]
    shapes:
      - {type: capsule, p0: [0.0, -0.1917365, 1.4101519], p1: [0.0, -0.2420945, 1.1245577], radius: 0.045}
  - name: forearm_r
    parent: upperarm_r
    color: [210, 166, 136]
    shapes:
      - {type: capsule, p0: [0.0, -0.2420945, 1.1245577], p1: [0.0, -0.2846383, 0.8832798], radius: 0.036}
  - name: hand_r
    parent: forearm_r
    color: [210, 166, 136]
    shapes:
      - {type: ellipsoid, center: [0.0, -0.3020031, 0.784799], radii: [0.02, 0.045, 0.09], rpy: [-0.174532925, 0.0, 0.0]}
  - name: thigh_r
    parent: pelvis
    color: [36, 52, 104]
    shapes:
      - {type: capsule, p0: [0.0, -0.09, 0.84], p1: [0.0, -0.09, 0.55], radius: 0.068}
  - name: shank_r
    parent: thigh_r
    color: [36, 52, 104]
    shapes:
      - {type: capsule, p0: [0.0, -0.09, 0.46], p1: [0.0, -0.09, 0.13], radius: 0.05}
  - name: foot_r
    parent: shank_r
    color: [96, 96, 104]
    shapes:
      - {type: box, center: [0.055, -0.09, 0.04], size: [0.27, 0.1, 0.08]}

# Standing at the world origin in the reference pose.
initial_pose:
  root: {position: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}

joints:
  - {name: lumbar_flex, segment: torso, axis: [0.0, 1.0, 0.0], point: [-0.02, 0.0, 1.03], limits: [-0.5, 1.3]}  # positive: lean forward
  - {name: lumbar_bend, segment: torso, axis: [-1.0, 0.0, 0.0], point: [-0.02, 0.0, 1.03], limits: [-0.5, 0.5]}  # positive: bend to the left
  - {name: lumbar_rot, segment: torso, axis: [0.0, 0.0, 1.0], point: [-0.02, 0.0, 1.03], limits: [-0.7, 0.7]}  # positive: turn to the left
  - {name: neck_flex, segment: head, axis: [0.0, 1.0, 0.0], point: [-0.01, 0.0, 1.5], limits: [-0.7, 0.9]}  # positive: nod forward
  - {name: neck_bend, segment: head, axis: [-1.0, 0.0, 0.0], point: [-0.01, 0.0, 1.5], limits: [-0.6, 0.6]}
  - {name: neck_rot, segment: head, axis: [0.0, 0.0, 1.0], point: [-0.01, 0.0, 1.5], limits: [-1.2, 1.2]}
  - {name: shoulder_l_flex, segment: upperarm_l, axis: [0.0, -1.0, 0.0], point: [0.0, 0.19, 1.42], limits: [-1.0, 3.1]}  # positive: arm forward
  - {name: shoulder_l_abd, segment: upperarm_l, axis: [1.0, 0.0, 0.0], point: [0.0, 0.19, 1.42], limits: [-0.6, 2.8]}  # positive: arm outward
  - {name: shoulder_l_rot, segment: upperarm_l, axis: [0.0, 0.173648178, -0.984807753], point: [0.0, 0.19, 1.42], limits: [-1.3, 1.3]}  # about the upper arm; positive: internal
  - {name: elbow_l, segment: forearm_l, axis: [0.0, -0.984807753, -0.173648178], point: [0.0, 0.2420945, 1.1245577], limits: [0.0, 2.6]}  # positive: flexion
  - {name: wrist_l_flex, segment: hand_l, axis: [0.0, 0.984807753, 0.173648178], point: [0.0, 0.287243, 0.8685077], limits: [-1.2, 1.2]}  # positive: palm side
  - {name: wrist_l_dev, segment: hand_l, axis: [1.0, 0.0, 0.0], point: [0.0, 0.287243, 0.8685077], limits: [-0.5, 0.5]}
  - {name: hip_l_flex, segment: thigh_l, axis: [0.0, -1.0, 0.0], point: [0.0, 0.09, 0.9], limits: [-0.5, 2.3]}  # positive: thigh forward
  - {name: hip_l_abd, segment: thigh_l, axis: [1.0, 0.0, 0.0], point: [0.0, 0.09, 0.9], limits: [-0.5, 0.9]}  # positive: leg outward
  - {name: hip_l_rot, segment: thigh_l, axis: [0.0, 0.0, -1.0], point: [0.0, 0.09, 0.9], limits: [-0.8, 0.8]}  # positive: internal
  - {name: knee_l, segment: shank_l, axis: [0.0, 1.0, 0.0], point: [0.0, 0.09, 0.5], limits: [-0.05, 2.5]}  # positive: flexion
  - {name: ankle_l_flex, segment: foot_l, axis: [0.0, -1.0, 0.0], point: [0.0, 0.09, 0.08], limits: [-0.9, 0.5]}  # positive: toes up (dorsiflexion)
  - {name: ankle_l_inv, segment: foot_l, axis: [-1.0, 0.0, 0.0], point: [0.0, 0.09, 0.08], limits: [-0.4, 0.5]}  # positive: sole inward (inversion)
  - {name: shoulder_r_flex, segment: upperarm_r, axis: [0.0, -1.0, 0.0], point: [0.0, -0.19, 1.42], limits: [-1.0, 3.1]}  # positive: arm forward
  - {name: shoulder_r_abd, segment: upperarm_r, axis: [-1.0, 0.0, 0.0], point: [0.0, -0.19, 1.42], limits: [-0.6, 2.8]}  # positive: arm outward
  - {name: shoulder_r_rot, segment: upperarm_r, axis: [0.0, 0.173648178, 0.984807753], point: [0.0, -0.19, 1.42], limits: [-1.3, 1.3]}  # about the upper arm; positive: internal
  - {name: elbow_r, segment: forearm_r, axis: [0.0, -0.984807753, 0.173648178], point: [0.0, -0.2420945, 1.1245577], limits: [0.0, 2.6]}  # positive: flexion
  - {name: wrist_r_flex, segment: hand_r, axis: [0.0, 0.984807753, -0.173648178], point: [0.0, -0.287243, 0.8685077], limits: [-1.2, 1.2]}  # positive: palm side
  - {name: wrist_r_dev, segment: hand_r, axis: [-1.0, 0.0, 0.0], point: [0.0, -0.287243, 0.8685077], limits: [-0.5, 0.5]}
  - {name: hip_r_flex, segment: thigh_r, axis: [0.0, -1.0, 0.0], point: [0.0, -0.09, 0.9], limits: [-0.5, 2.3]}  # positive: thigh forward
  - {name: hip_r_abd, segment: thigh_r, axis: [-1.0, 0.0, 0.0], point: [0.0, -0.09, 0.9], limits: [-0.5, 0.9]}  # positive: leg outward
  - {name: hip_r_rot, segment: thigh_r, axis: [0.0, 0.0, 1.0], point: [0.0, -0.09, 0.9], limits: [-0.8, 0.8]}  # positive: internal
  - {name: knee_r, segment: shank_r, axis: [0.0, 1.0, 0.0], point: [0.0, -0.09, 0.5], limits: [-0.05, 2.5]}  # positive: flexion
  - {name: ankle_r_flex, segment: foot_r, axis: [0.0, -1.0, 0.0], point: [0.0, -0.09, 0.08], limits: [-0.9, 0.5]}  # positive: toes up (dorsiflexion)
  - {name: ankle_r_inv, segment: foot_r, axis: [1.0, 0.0, 0.0], point: [0.0, -0.09, 0.08], limits: [-0.4, 0.5]}  # positive: sole inward (inversion)

# 2D keypoints of pose detectors (COCO-17, HALPE-26, BODY_25, BlazePose-33; names in
# constrained_mocap_ros/keypoints/sets.py) -> model points: a segment and an offset (m) from the
# segment frame's origin (its first joint point) in reference-configuration axes; no offset = the
# joint centre. Merged by name like the other lists (models that include this file inherit it);
# a detector's set uses the names it has (constrained_mocap_ros/keypoints/mapping.py).
keypoints:
  - {name: nose, segment: head, offset: [0.12, 0.0, 0.13]}
  - {name: left_eye, segment: head, offset: [0.095, 0.032, 0.165]}
  - {name: right_eye, segment: head, offset: [0.095, -0.032, 0.165]}
  - {name: left_eye_inner, segment: head, offset: [0.1, 0.018, 0.165]}
  - {name: right_eye_inner, segment: head, offset: [0.1, -0.018, 0.165]}
  - {name: left_eye_outer, segment: head, offset: [0.085, 0.048, 0.165]}
  - {name: right_eye_outer, segment: head, offset: [0.085, -0.048, 0.165]}
  - {name: left_ear, segment: head, offset: [0.01, 0.08, 0.135]}
  - {name: right_ear, segment: head, offset: [0.01, -0.08, 0.135]}
  - {name: mouth_left, segment: head, offset: [0.105, 0.022, 0.085]}
  - {name: mouth_right, segment: head, offset: [0.105, -0.022, 0.085]}
  - {name: head, segment: head, offset: [0.02, 0.0, 0.25]}            # HALPE head top
  - {name: neck, segment: torso, offset: [0.01, 0.0, 0.43]}           # between the shoulders
  - {name: left_shoulder, segment: upperarm_l}
  - {name: right_shoulder, segment: upperarm_r}
  - {name: left_elbow, segment: forearm_l}
  - {name: right_elbow, segment: forearm_r}
  - {name: left_wrist, segment: hand_l}
  - {name: right_wrist, segment: hand_r}
  - {name: left_index, segment: hand_l, offset: [0.0, -0.0072, -0.1029]}   # knuckles; palms face backwards
  - {name: right_index, segment: hand_r, offset: [0.0, 0.0072, -0.1029]}
  - {name: left_pinky, segment: hand_l, offset: [0.0, 0.0452, -0.0834]}
  - {name: right_pinky, segment: hand_r, offset: [0.0, -0.0452, -0.0834]}
  - {name: left_thumb, segment: hand_l, offset: [0.02, -0.0258, -0.0554]}
  - {name: right_thumb, segment: hand_r, offset: [0.02, 0.0258, -0.0554]}
  - {name: mid_hip, segment: pelvis, offset: [0.0, 0.0, -0.05]}       # between the hip joints
  - {name: left_hip, segment: thigh_l}
  - {name: right_hip, segment: thigh_r}
  - {name: left_knee, segment: shank_l}
  - {name: right_knee, segment: shank_r}
  - {name: left_ankle, segment: foot_l}
  - {name: right_ankle, segment: foot_r}
  - {name: left_heel, segment: foot_l, offset: [-0.075, 0.0, -0.06]}
  - {name: right_heel, segment: foot_r, offset: [-0.075, 0.0, -0.06]}
  - {name: left_big_toe, segment: foot_l, offset: [0.18, -0.02, -0.05]}
  - {name: right_big_toe, segment: foot_r, offset: [0.18, 0.02, -0.05]}
  - {name: left_small_toe, segment: foot_l, offset: [0.15, 0.035, -0.05]}
  - {name: right_small_toe, segment: foot_r, offset: [0.15, -0.035, -0.05]}
  - {name: left_foot_index, segment: foot_l, offset: [0.18, 0.0, -0.05]}
  - {name: right_foot_index, segment: foot_r, offset: [0.18, 0.0, -0.05]}

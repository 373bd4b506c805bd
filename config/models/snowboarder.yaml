# snowboarder: the human on a snowboard (paper sec. 3.2, Fig. 4).
#
# The board is rigid to the left foot (gear segment `board`, child of foot_l, no joint); the right
# boot is held in its binding by three non-collinear point-point constraints (right_boot_binding:
# heel, toe and outer edge of the right sole onto the same points of the right binding).
# DOF (model info): 6 + 30 = 36 unknowns, constraint rank 6, 30 DOF left.
#
# Reference configuration (all joints 0): the board lies under the standing athlete, its long axis
# along y (sideways stance, the athlete faces +x), its top at z = 0 under the soles; the left
# binding under the left foot (y = 0.09), the right binding 0.50 m to the right (y = -0.41):
# stance 0.5 m, both bindings straight across the board.

include: human.yaml   # also its keypoints: section (detector keypoints -> model points)
name: snowboarder
description: Human on a snowboard rigid to the left foot; right boot held in its binding by three point-point constraints.

segments:
  - name: board
    parent: foot_l
    gear: true
    origin: [0.055, -0.16, -0.01]     # board centre
    color: [28, 132, 196]
    shapes:
      - {type: box, center: [0.055, -0.16, -0.01], size: [0.25, 1.45, 0.02]}
      - {type: ellipsoid, center: [0.055, 0.565, -0.005], radii: [0.125, 0.05, 0.012]}    # nose
      - {type: ellipsoid, center: [0.055, -0.885, -0.005], radii: [0.125, 0.05, 0.012]}   # tail
      - {type: box, center: [-0.095, 0.09, 0.08], size: [0.02, 0.12, 0.14]}              # left highback
      - {type: box, center: [-0.095, -0.41, 0.08], size: [0.02, 0.12, 0.14]}             # right highback
      - {type: box, center: [0.055, -0.41, 0.005], size: [0.27, 0.12, 0.01]}             # right base plate

# Standing on the board (flat on z = 0, centred at the origin), knees slightly bent, arms a little
# out; solved with the binding constraints (all pairs within 3 mm) and rounded to 1e-4.
initial_pose:
  root: {position: [-0.0508, 0.0172, -0.0155], rpy: [0.0001, 0.001, -0.0002]}
  joints:
    lumbar_flex: 0.15
    shoulder_l_flex: 0.2
    shoulder_l_abd: 0.25
    elbow_l: 0.4
    hip_l_flex: 0.2991
    hip_l_abd: 0.1735
    hip_l_rot: 0.0513
    knee_l: 0.4518
    ankle_l_flex: 0.1623
    ankle_l_inv: 0.1903
    shoulder_r_flex: 0.2
    shoulder_r_abd: 0.25
    elbow_r: 0.4
    hip_r_flex: 0.2898
    hip_r_abd: 0.2043
    hip_r_rot: 0.0577
    knee_r: 0.4299
    ankle_r_flex: 0.1516
    ankle_r_inv: 0.1045


constraints:
  - name: right_boot_binding
    type: point_point
    weight: 50.0
    pairs:      # right sole (heel, toe, outer edge) onto the right binding: board points = foot points - 0.32 y
      - {segment_a: foot_r, point_a: [-0.06, -0.09, 0.0], segment_b: board, point_b: [-0.06, -0.41, 0.0]}
      - {segment_a: foot_r, point_a: [0.17, -0.09, 0.0], segment_b: board, point_b: [0.17, -0.41, 0.0]}
      - {segment_a: foot_r, point_a: [0.05, -0.13, 0.0], segment_b: board, point_b: [0.05, -0.45, 0.0]}

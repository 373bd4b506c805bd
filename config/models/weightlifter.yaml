# weightlifter: the human holding a barbell, standing on the floor. The fourth sport, added as this
# one file and no code (the generality check of issue 3).
#
# The barbell is rigid to the left hand (gear segment `barbell`, child of hand_l, no joint); the
# right hand grips the bar by two point-point constraints along the bar axis (the hand may still
# turn about the bar); each foot stands flat on the floor by three point-to-world constraints
# (heel, toe, outer edge of the sole). A rower was considered: its seat slides on a rail, which
# needs a prismatic joint or a point-on-line constraint, neither of which the format has yet.
# DOF (model info): 6 + 30 = 36 unknowns, constraint rank 5 + 6 + 6 = 17, 19 DOF left.
#
# Reference configuration (all joints 0): the bar (Olympic, 2.2 m, 0.45 m plates) lies along y
# through both fists, 0.80 m high, hands 0.60 m apart (overhand grip: palms face backwards).

include: human.yaml
name: weightlifter
description: Human holding a barbell rigid to the left hand, right hand on the bar, feet flat on the floor.

segments:
  - name: barbell
    parent: hand_l
    gear: true
    origin: [-0.012, 0.0, 0.7995711]  # bar centre
    color: [190, 192, 198]
    shapes:
      - {type: capsule, p0: [-0.012, -0.64, 0.7995711], p1: [-0.012, 0.64, 0.7995711], radius: 0.014}    # bar
      - {type: capsule, p0: [-0.012, 0.64, 0.7995711], p1: [-0.012, 1.09, 0.7995711], radius: 0.025}     # left sleeve
      - {type: capsule, p0: [-0.012, -0.64, 0.7995711], p1: [-0.012, -1.09, 0.7995711], radius: 0.025}   # right sleeve
      - {type: ellipsoid, center: [-0.012, 0.75, 0.7995711], radii: [0.225, 0.03, 0.225]}               # left plate
      - {type: ellipsoid, center: [-0.012, -0.75, 0.7995711], radii: [0.225, 0.03, 0.225]}              # right plate

# Standing with the bar in front of the thighs, knees and hips a little bent; solved with the
# constraints (all pairs within 1 mm) and rounded to 1e-4.
initial_pose:
  root: {position: [-0.1077, 0.0, -0.0221], rpy: [0.0, 0.0196, 0.0]}
  joints:
    lumbar_flex: 0.25
    neck_flex: -0.2
    shoulder_l_flex: 0.35
    hip_l_flex: 0.3411
    knee_l: 0.4089
    ankle_l_flex: 0.0911
    ankle_l_inv: -0.0003
    shoulder_r_flex: 0.35
    hip_r_flex: 0.3411
    knee_r: 0.4089
    ankle_r_flex: 0.0911
    ankle_r_inv: -0.0003


constraints:
  - name: right_hand_on_bar
    type: point_point
    weight: 50.0
    pairs:      # two points along the bar axis inside the right fist
      - {segment_a: hand_r, point_a: [-0.012, -0.2743984, 0.7995711], segment_b: barbell, point_b: [-0.012, -0.2743984, 0.7995711]}
      - {segment_a: hand_r, point_a: [-0.012, -0.3243984, 0.7995711], segment_b: barbell, point_b: [-0.012, -0.3243984, 0.7995711]}
  - name: feet_on_floor
    type: point_world
    weight: 50.0
    points:     # heel, toe, outer edge of each sole, where they stand in the reference configuration
      - {segment: foot_l, point: [-0.06, 0.09, 0.0], world: [-0.06, 0.09, 0.0]}
      - {segment: foot_l, point: [0.17, 0.09, 0.0], world: [0.17, 0.09, 0.0]}
      - {segment: foot_l, point: [0.05, 0.13, 0.0], world: [0.05, 0.13, 0.0]}
      - {segment: foot_r, point: [-0.06, -0.09, 0.0], world: [-0.06, -0.09, 0.0]}
      - {segment: foot_r, point: [0.17, -0.09, 0.0], world: [0.17, -0.09, 0.0]}
      - {segment: foot_r, point: [0.05, -0.13, 0.0], world: [0.05, -0.13, 0.0]}

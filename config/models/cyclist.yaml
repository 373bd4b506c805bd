# cyclist: the human on a static fitness bike (paper sec. 3.2, Fig. 5).
#
# The pedal crank is ONE extra joint in the open chain: the left pedal is rigid to the left foot
# (gear segment pedal_l, child of foot_l, no joint), and the crank (axle, both crank arms, chain
# ring, right pedal) hangs on the left pedal through the revolute joint pedal_l_spindle (the pedal
# spindle, axis y). The loop is closed by seven point-point constraints, as in the paper:
#   hands_on_bar         4  two points across each palm held on the handlebar grips (world)
#   right_foot_on_pedal  1  the right foot's pedal point on the crank's right pedal
#   pedal_axle_on_bike   2  both ends of the crank axle held at the bottom bracket (world)
# DOF (model info): 6 + 31 = 37 unknowns, constraint rank 5 + 5 + 3 + 5 = 18, 19 DOF left.
#
# Bike, world frame (athlete faces +x, bike centre plane y = 0): bottom bracket (crank axle
# centre) at (0, 0, 0.30), axle ends at y = +-0.07, crank length 0.17 m, pedal centres at
# y = +-0.11; saddle top 0.95 m high at x = -0.20; handlebar 1.05 m high at x = 0.35
# (0.55 m ahead of the saddle), grips at y = +-0.20..0.25.
#
# Reference configuration of the gear (all joints 0): the left pedal centre sits under the ball of
# the standing left foot, P_l = (0.12, 0.09, -0.0125), and the crank is the bike's crank with its
# left arm pointing forward, shifted by t = (-0.05, -0.02, -0.3125) (bike coordinates + t).

include: human.yaml   # also its keypoints: section (detector keypoints -> model points)
name: cyclist
description: Human on a static fitness bike; pedal crank as one extra joint; three constraint sets, seven points (hands and axle to the world, right foot to its pedal).

segments:
  - name: pedal_l                     # rigid to the left foot (clipless pedal)
    parent: foot_l
    gear: true
    origin: [0.12, 0.09, -0.0125]
    color: [30, 30, 30]
    shapes:
      - {type: box, center: [0.12, 0.09, -0.0125], size: [0.1, 0.09, 0.025]}
  - name: crank                       # axle + both crank arms + chain ring + right pedal
    parent: pedal_l
    gear: true
    origin: [-0.05, -0.02, -0.0125]   # the axle centre (bottom bracket)
    color: [175, 175, 185]
    shapes:
      - {type: capsule, p0: [0.12, 0.04, -0.0125], p1: [0.12, 0.08, -0.0125], radius: 0.008}    # left spindle
      - {type: capsule, p0: [-0.05, 0.055, -0.0125], p1: [0.12, 0.055, -0.0125], radius: 0.012}  # left arm
      - {type: capsule, p0: [-0.05, 0.05, -0.0125], p1: [-0.05, -0.09, -0.0125], radius: 0.02}   # axle
      - {type: ellipsoid, center: [-0.05, -0.075, -0.0125], radii: [0.1, 0.005, 0.1]}            # chain ring
      - {type: capsule, p0: [-0.05, -0.095, -0.0125], p1: [-0.22, -0.095, -0.0125], radius: 0.012} # right arm
      - {type: capsule, p0: [-0.22, -0.09, -0.0125], p1: [-0.22, -0.17, -0.0125], radius: 0.02}   # right pedal

joints:
  - {name: pedal_l_spindle, segment: crank, axis: [0.0, 1.0, 0.0], point: [0.12, 0.09, -0.0125], limits: [-.inf, .inf]}

# Seated, left pedal forward (crank at 3 o'clock), hands on the grips; solved with the constraints
# (all pairs within 2 mm) and rounded to 1e-4.
initial_pose:
  root: {position: [-0.287, -0.0017, 0.1178], rpy: [-0.0028, 0.1239, -0.0001]}
  joints:
    lumbar_flex: 0.1229
    lumbar_bend: -0.0034
    lumbar_rot: 0.0003
    neck_flex: -0.35
    shoulder_l_flex: 0.8419
    shoulder_l_abd: -0.1155
    shoulder_l_rot: -0.0013
    elbow_l: 0.2934
    wrist_l_flex: 0.0201
    wrist_l_dev: -0.038
    hip_l_flex: 1.1735
    hip_l_abd: 0.0151
    hip_l_rot: 0.0299
    knee_l: 1.3078
    ankle_l_flex: 0.1241
    ankle_l_inv: 0.0207
    shoulder_r_flex: 0.8426
    shoulder_r_abd: -0.1119
    shoulder_r_rot: -0.0013
    elbow_r: 0.2928
    wrist_r_flex: 0.02
    wrist_r_dev: -0.0396
    hip_r_flex: 0.9612
    hip_r_abd: 0.0201
    hip_r_rot: 0.0173
    knee_r: 1.6376
    ankle_r_flex: -0.0414
    ankle_r_inv: -0.0031
    pedal_l_spindle: -0.1189


constraints:
  - name: hands_on_bar
    type: point_world
    weight: 50.0
    points:     # across the fist (+-0.025 m along the palm's width) onto the grips
      - {segment: hand_l, point: [-0.012, 0.2747782, 0.7952299], world: [0.35, 0.2, 1.05]}
      - {segment: hand_l, point: [-0.012, 0.3240185, 0.8039123], world: [0.35, 0.25, 1.05]}
      - {segment: hand_r, point: [-0.012, -0.2747782, 0.7952299], world: [0.35, -0.2, 1.05]}
      - {segment: hand_r, point: [-0.012, -0.3240185, 0.8039123], world: [0.35, -0.25, 1.05]}
  - name: right_foot_on_pedal
    type: point_point
    weight: 50.0
    pairs:      # the right foot's pedal point (mirror of P_l) on the crank's right pedal centre
      - {segment_a: foot_r, point_a: [0.12, -0.09, -0.0125], segment_b: crank, point_b: [-0.22, -0.13, -0.0125]}
  - name: pedal_axle_on_bike
    type: point_world
    weight: 50.0
    points:     # the two ends of the crank axle at the bottom bracket
      - {segment: crank, point: [-0.05, 0.05, -0.0125], world: [0.0, 0.07, 0.3]}
      - {segment: crank, point: [-0.05, -0.09, -0.0125], world: [0.0, -0.07, 0.3]}

world_objects:
  - name: bike_frame
    color: [52, 54, 60]
    shapes:
      - {type: capsule, p0: [-0.45, 0.0, 0.05], p1: [0.55, 0.0, 0.05], radius: 0.03}      # base rail
      - {type: capsule, p0: [-0.45, 0.25, 0.03], p1: [-0.45, -0.25, 0.03], radius: 0.03}  # rear foot
      - {type: capsule, p0: [0.55, 0.25, 0.03], p1: [0.55, -0.25, 0.03], radius: 0.03}    # front foot
      - {type: capsule, p0: [-0.1, 0.0, 0.05], p1: [-0.03, 0.0, 0.27], radius: 0.03}      # bracket strut
      - {type: capsule, p0: [-0.03, 0.0, 0.33], p1: [-0.19, 0.0, 0.86], radius: 0.025}    # seat tube
      - {type: capsule, p0: [0.02, 0.0, 0.32], p1: [0.3, 0.0, 0.8], radius: 0.03}         # down tube
      - {type: capsule, p0: [0.45, 0.0, 0.05], p1: [0.3, 0.0, 0.95], radius: 0.03}        # front column
      - {type: capsule, p0: [0.3, 0.0, 0.95], p1: [0.35, 0.0, 1.05], radius: 0.02}        # stem
      - {type: capsule, p0: [0.35, 0.28, 1.05], p1: [0.35, -0.28, 1.05], radius: 0.013}   # handlebar
      - {type: ellipsoid, center: [0.0, 0.0, 0.3], radii: [0.045, 0.05, 0.045]}           # bracket shell
  - name: saddle
    color: [20, 20, 22]
    shapes:
      - {type: ellipsoid, center: [-0.2, 0.0, 0.925], radii: [0.13, 0.08, 0.025]}
      - {type: capsule, p0: [-0.19, 0.0, 0.86], p1: [-0.2, 0.0, 0.91], radius: 0.015}
  - name: flywheel
    color: [150, 152, 160]
    shapes:
      - {type: ellipsoid, center: [0.48, 0.0, 0.33], radii: [0.22, 0.025, 0.22]}

# Tracker core parameters (region.TrackerConfig): the ROS parameter file of the tracker node
# (`--params-file config/tracker.yaml`) and the `--config` of the offline `constrained-mocap track`,
# so both run the same configuration. Keys are TrackerConfig field names; the node declares them
# from the dataclass and validates every change with it. Node-side keys: config/tracker_node.yaml.
# Generated from the dataclass defaults: constrained-mocap run --write-params config
tracker:
  ros__parameters:
    # maximum solver iterations per pyramid level.
    iterations: 6
    # stop when the largest segment-origin displacement of an iteration, averaged over the last three iterations, is below this (m).
    epsilon: 0.001
    # the level ``k`` levels above the finest refined one stops at ``epsilon * epsilon_level_factor**k``: a coarse level is there for the capture range, and its pixels are ``2**k`` times larger, so the finest level's tolerance asks more of it than its images resolve. The snowboarder at 30 Hz (two levels a set, 7 x VGA, 100 sets interleaved): 2 gave 17.0 iterations a set against 19.3, 1.13x faster, MPJPE 6.0 mm either way; 3: 16.2, 1.10x, 6.0 mm. 1: every level the same tolerance (before 2026-12-24).
    epsilon_level_factor: 2.0
    # iterations per level before the epsilon test applies.
    min_iterations: 2
    # a level whose first step moves a segment origin more than this (m) may run ``iterations`` more (the epsilon test still ends it early); 0: never. The first step is large where the constant-velocity prediction was far off: an abrupt start or stop (the snowboarder's take-offs and landings, where the error doubled for 2-4 frames). Snowboarder 320x240 JPEG 90, 300 frames: 8.38 -> 8.18 mm with 9 % of the frames given 12 iterations (the 4 frames after each such event 12.2 -> 10.9 mm; every frame 12 iterations: 8.50 from 8.62 at 1.7x the time); 12 mm: 8.23.
    far_step_m: 0.009
    # number of image pyramid levels (1 = full resolution only).
    pyramid_levels: 1
    # pyramid level the refinement stops at (0: full resolution; 1: every frame is tracked on half-size images, ~4x fewer pixels to bin and 2x fewer contour samples, but on the 30 Hz 7 x VGA snowboarder slower and less accurate: 1.41x the time a set, 21.6 against 6.0 mm, with more iterations; pipeline/live.py). The levels refined are ``finest_level .. finest_level + pyramid_levels - 1``; the confidence and the residual are then in that level's pixels.
    finest_level: 0
    # CIELab a/b bins at ``reference_focal_px``; each camera scales them by its pixel scale (8 at 320x240; region/pixel_scale.py).
    density_bins: 16
    # CIELab L bins. 16, as many as a and b get: a JPEG (4:2:0) carries a and b at half the image's resolution, so along a contour only L is sharp; with 8 L bins the force split relied on the blurred chroma (320x240 JPEG 90, cyclist at the true pose: mean |shift| 1.05 px; 0.70 px with 4:4:4 chroma; 0.91 px with 16 L bins).
    l_bins: 16
    # weight of the newest frame in the colour densities, (0, 1].
    forgetting: 0.3
    # background band width (px at ``reference_focal_px``, full resolution).
    band_px: 20
    # pyramid level the colour densities are estimated at (clipped to the levels).
    density_level: 0
    # adapt each camera's colour densities every this many confident frames; the rig's cameras take turns (:meth:`Tracker._density_turn`), so each frame updates about 1/``density_interval`` of them.
    density_interval: 2
    # contour sample spacing (px at ``reference_focal_px``, at each level); a camera at or above the reference scales it by its pixel scale, a smaller one by the square of it (at least 1 px; :func:`.pixel_scale.scaled_spacing_px`): 1.25 px at 320x240, twice the samples per segment of 640x480, where each is twice as coarse on the body (snowboarder 320x240 JPEG 90, 300 frames: 8.99 mm with 2.5 px, 8.60 mm).
    contour_spacing_px: 5.0
    # re-render silhouettes every this many iterations (in between, the contour points are re-projected at the new pose). 3 renders twice in 6 iterations; on 300-frame VGA bags it was as accurate as 2 and 6 (snowboarder 6.03 / 6.08 / 6.06 mm, cyclist 6.01 / 6.05 / 6.05 mm for 3 / 2 / 6) and ~1.2x faster than 2.
    silhouette_every: 3
    # K samples each side of the contour along the normal at ``reference_focal_px`` (1 px steps there); each camera scales K by its pixel scale (rounded half up, at least 3), so the search spans the same distance on the body at any image size: 3 at 320x240, where 5 px reach across a forearm (cyclist 320x240 JPEG, 120 frames: 11.5 mm with 5, 9.6 mm with 3).
    search_samples: 5
    # distance between normal samples (px, at each level).
    sample_step_px: 1.0
    # where the force split puts the edge within the pixel: 'mid', where the two samples next to it cross halfway between the object side's and the background side's levels, or 'zero', where they cross 0 (region/forces.py). A lens blurs the two colours into each other at the edge, and the more distinct side's evidence is the larger, so its zero crossing lies toward the less distinct side. Snowboarder 320x240 JPEG 90 at the true pose (30 frames): weighted mean shift +0.24 -> +0.20 px (head +0.68 -> +0.65, forearms +0.60 / +0.47 -> +0.54 / +0.43, board +0.35 -> +0.27); tracked, 300 frames: 8.62 -> 8.38 mm. 'luma' (default): where the two samples' linear-light luminance crosses halfway between the two sides' luminance levels, where they differ enough (``luma_contrast``), else as 'mid'. The lens blurs radiance and the camera's gamma then bends the blur, so in display values (and in colour bins) a bright segment on a darker background reads large and a dark one small: at the true pose (snowboarder 320x240 JPEG 90, 60 frames) the display-luminance crossing lies +0.25 px out for the head and -0.16 px in for the pelvis, the linear one +0.08 / +0.08 px; tracked the body read stretched (head, arms, torso 3-6 mm high in the pelvis frame).
    split_level: luma
    # the 'luma' split places the edge from the luminance where the two sides' luminance levels differ by at least this fraction of the brighter one (a ratio, the same at any image size); elsewhere (red against green of equal luminance) the colour evidence's 'mid' crossing.
    luma_contrast: 0.3
    # vertex cap per convex part for silhouettes.
    max_vertices_per_part: 128
    # margin of the per-frame crop around the predicted silhouette (px at ``reference_focal_px``, full res).
    roi_margin_px: 32
    # focal length (px) at which the px settings marked so hold: the shipped rigs at 640x480 (fx 454-467). Each camera multiplies them by its ``fx / reference_focal_px`` (region/pixel_scale.py), so a segment gets the same contour samples and density pixels at any image size; 0 takes them in every camera's own pixels.
    reference_focal_px: 460.0
    # master switch of the soft constraints.
    use_constraints: true
    # names of constraint sets to leave out.
    disabled_constraints: []
    # multiplies every constraint set's weight.
    constraint_weight_scale: 1.0
    # distance (m) at which the solver's robust loss down-weights a correspondence.
    robust_scale: 0.02
    # initial Levenberg-Marquardt lambda ('adaptive') or Tikhonov weight ('fixed').
    damping: 0.001
    # the solver's 'adaptive' (cost-checked LM) or 'fixed' (one damped solve).
    damping_mode: adaptive
    # total weight of the temporal prior (three points per segment toward the predicted pose) relative to the total weight of the image correspondences (0: off), at ``reference_focal_px``; a rig of smaller images weighs it ``1 / pixel scale`` times more (the mean over its cameras; :func:`.pixel_scale.prior_weight_factor`): 0.1 at 320x240, where the contour rows are twice as coarse on the body.
    prior_weight: 0.05
    # weight of the 2D keypoint rows (``keypoints=`` of ``process``) relative to the contour rows (the solver's ``keypoint_weight``; 0: keypoints ignored, exactly the tracker without them).
    keypoint_weight: 0.0
    # distance (m) at which the keypoint rows' robust loss (Cauchy) down-weights a keypoint: keypoints much farther than this from the model barely pull (at 0.05 a start 0.3 m off stayed 0.2 m off; a detector's landmark is some cm from the model point even when right).
    keypoint_robust_scale: 0.3
    # a lost frame whose keypoint rows fit the estimate better than this (median point-line distance, m) resets the tracker to the estimate (densities afresh): the re-initialisation from keypoints, counted as ``keypoint_resets``.
    keypoint_reset_m: 0.05
    # a limb (arm, leg, head: keypoints/limbs.py) whose keypoints' model points are farther than this (median, m) from the triangulated keypoints disagrees.
    keypoint_limb_reinit_m: 0.1
    # a limb that disagrees this many frames in a row is re-fitted to the frame's keypoint rays (its joint angles only, the body kept) and the tracker goes on from there (``limb_reinitialisations``; the next frame's reasons say which limb). 0: never. A limb's lone bad frame is the detector's or the triangulation's (on the real Pose2Sim clip: single frames 0.2-0.6 m off), hence several in a row.
    keypoint_limb_reinit_frames: 3
    # a step moving any segment origin more than this is scaled down (m).
    max_step_m: 0.05
    # confidence below which a frame counts as lost.
    confidence_threshold: 0.35
    # a contour sample counts as agreeing in the frame's confidence when the image's object/background split is within this of the model's contour (px of the image; half the default normal search). The per-segment decisions (limb search, density trust) keep 1.5 px. 1.5 marked every frame of the real Pose2Sim clip lost while head and torso were on the person (the capsule model's outline misfits a real body by 2-3 px there); see region/confidence.py.
    confidence_agreement_px: 2.5
    # constraint distance at which the confidence factor is exp(-1) (m).
    constraint_tolerance_m: 0.05
    # search-range multiplier for frames after a lost frame.
    recovery_search_scale: 2.0
    # a camera whose image is byte-identical to its previous image this many frames in a row counts as frozen (a stalled driver repeating its last frame): its image gets weight 0 (not used) until it changes; every repeat is flagged in the reasons and counted (``repeated_images``, ``frozen_camera``). 0: never.
    frozen_after_frames: 3
    # use constant-velocity prediction (else the last pose).
    constant_velocity: true
    # the constant-velocity prediction extrapolates the velocity of the last two tracked frame sets (their change over their stamps' difference) over the time since the last one, at most this long (ms); 0, or stamps that do not increase: the last change once more, per processed frame. The same for every frame at a fixed rate; after dropped sets the guess follows the time, not the frame count (region/prediction.py). Kept 100 Hz VGA cyclist (seed 99), sets at gaps of 10,13,17 frames: 31.1 mm per frame, 12.8 mm per unit time. 200 keeps every gap up to 200 ms a full constant velocity (a fixed stride as before until a set is lost); 40 suits the hopping snowboarder together with ``gap_max_levels`` 3 (see there).
    prediction_horizon_ms: 200.0
    # a frame more than this after the previous tracked one (dropped sets, a slower rig) gets one more pyramid level, as the recovery path does (ms; 0: never). Every 4th frame of the 100 Hz snowboarder (40 ms): 133.5 mm and 34 of 75 frames lost with one level, 14.7 mm and none lost with two; every 2nd (20 ms) tracks with one.
    gap_level_ms: 25.0
    # levels a gap may add: one above ``gap_level_ms``, one more each time the gap doubles (50, 100 ms ...), at most this many (0: none, whatever ``gap_level_ms``), and beyond the first only while the coarsest level keeps the narrowest camera 80 px wide (Tracker's MIN_LEVEL_WIDTH_PX: 3 at 640x480, 2 at 320x240, 1 at 160x120). Every 13th set of the kept 100 Hz VGA snowboarder (130 ms): 362 mm, 10 of 24 lost with 1; 90 mm, none lost with 3, ``prediction_horizon_ms`` 40 and ``gap_prior_factor`` 0.5 (the cyclist: 13.0 -> 31.6 mm). The added levels cost ~2x per set, so live, where the gap is the time a set takes, they make the gaps longer (bench-nodes 7 x VGA at 30 Hz: 1.9 sets/s tracked instead of 5.1); 1 (the default) adds no cost: for offline replays of a slow rig.
    gap_max_levels: 1
    # the temporal prior's weight is multiplied by this for every level a gap adds: the prediction it pulls toward is worse the longer the gap (1: unchanged).
    gap_prior_factor: 1.0
    # clamp joint angles to the model's limits after each step.
    clamp_joint_limits: true
    # run the limb hypothesis search for limbs whose contour disagrees.
    limb_search: true
    # contour agreement of a segment below which its limb is searched.
    limb_agreement: 0.4
    # a segment needs this many contour samples to be judged.
    limb_min_samples: 6
    # joint-angle offsets tried (rad, both signs).
    limb_search_deltas: [0.4]
    # region-energy gain per contour sample a hypothesis must bring.
    limb_energy_gain: 1.0
    # segments searched per frame (worst first).
    limb_search_max_segments: 4
    # segments of a searched limb chain (the segment and its ancestors).
    limb_chain_depth: 2
    # while a segment keeps disagreeing, search it again after this many frames (it is searched at once when its agreement drops, unless backed off: ``limb_retry_max_interval``). 1 (every frame) is needed to recover the snowboarder's arms (100 frames: 6.8 mm; 2: 34.7 mm); 10 suits the cyclist, whose hands/feet disagree chronically (60 frames: 3.8 mm at 64 instead of ~150 ms).
    limb_retry_interval: 1
    # a search that moves nothing doubles its segment's retry interval (from ``limb_retry_interval``) up to this many frames, also across drops of its agreement; one that moves it sets it back. So a chronic disagreement that searches cannot fix (the cyclist's foot on the pedal) costs little, while a limb the search does bring back (the snowboarder's arms) keeps being searched every frame. 1: no back-off. The 30 Hz 4 x VGA cyclist, 390 sets interleaved against 1: 4 1.12x the frame rate at 5.13 against 5.01 mm, 8 1.16x at 5.21 mm; the 300-frame VGA snowboarder is the same to the micrometre (3.312 mm; every 3rd set: 5.177 mm).
    limb_retry_max_interval: 4
    # every this many frames also search segments with too few contour samples (hidden limbs); 0 never.
    limb_hidden_interval: 0
    # track gear segments' silhouettes too.
    include_gear: true
    # the model's static world objects (bike frame) hide model contours.
    world_occluders: true
    # track each frame set with at most this many of its usable cameras, spread over the rig (0: all). The live tracker's ``camera_subset`` effort step; see :func:`.camera_choice.spread_cameras` for which ones. The others' images are not used that frame (a reason says so; not counted missing); their colour densities wait.
    camera_subset: 0
    # threads for the per-camera work of a frame (crops and bins, silhouettes and forces; 1: the calling thread only). Default 2: the kernels and OpenCV release the GIL, so a second core overlaps them (2-core machine, 2026-12-25: 0.86-0.92x the time of ``threads: 1`` offline on the 7-camera snowboarder and 4-camera cyclist takes, the same poses; live at 100 Hz 0.93-0.96x the rate, the in-process source's decoding needing that core; see the README's kernels section).
    threads: 2
    # worker processes for the per-camera work (silhouettes, forces, region energies, densities); the cameras are split between them and the tracker's own process. -1: one per usable core beyond the first (at most one per camera beyond the tracker's own share; 1 on a 2-core machine); 0 (default): all cameras in this process. On the 2-core machine of 2026-12-24 one worker (holding the smaller share) gave 1.10-1.14x offline (7 x VGA at 100 Hz, the 30 Hz snowboarder and cyclist, interleaved) and slowed the live tracker, whose in-process source then had no core of its own (cyclist 4 x VGA at 30 Hz: 23.0-23.9 sets/s, 13.1-17.8 mm with one worker; 28.0-29.0 sets/s, 7.0-10.8 mm without). Earlier, on a loaded 2-core machine, one worker gave 1.2x offline; with more cores it may pay: measure with ``bench tracker --compare workers=-1``.
    workers: 0
    # OpenBLAS threads of the process set by the tracker (0: leave unchanged); 1 is fastest for its small systems on a shared 2-core machine (see region/blas.py).
    blas_threads: 1
    # the per-camera hot path (contour sampling, force split, back-projection) as compiled numba kernels ('numba'), the numpy reference ('numpy'), or numba when it imports ('auto'); see kernels/__init__.py.
    kernels: auto
    # with compiled kernels, each solver step as one compiled call (the same sequence as the step composed in Python, equal to round-off; False: composed).
    fused_step: true
    # the colour density update of a frame (the cameras of the tracker's own process) runs on a helper thread while :meth:`Tracker.process` returns and the next frame prepares its images; the next frame's forces wait for it, so the poses are the same (region/group_calls.py ``LocalGroup``). The time the next frame waits is its ``density_wait``. Read when the tracker is built.
    background_densities: true

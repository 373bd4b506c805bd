# Tracker node parameters (pipeline.node_configs.TrackerNodeConfig): inputs, topics, synchronisation,
# queueing. Pass together with config/tracker.yaml:
#   tracker --ros-args --params-file config/tracker.yaml --params-file config/tracker_node.yaml
# slop, partial_timeout, stale_timeout, diagnostics_period in seconds.
# Generated from the dataclass defaults: constrained-mocap run --write-params config
tracker:
  ros__parameters:
    # Model name or YAML path; '' = from ``description_bag``, or without it from the /mocap/model topic (latched std_msgs/String).
    model: ''
    # Rig name or YAML path; '' = from ``description_bag``, or without it from the /mocap/rig topic (latched std_msgs/String).
    rig: ''
    # A bag whose /mocap/model, /mocap/rig and first ground-truth pose give model, rig and initial pose, as the offline ``track`` does.
    description_bag: ''
    # Cameras to track (rig names); empty = every rig camera (then a tracker waiting for /mocap/rig subscribes to the images only once the rig arrived).
    cameras: []
    # Initial-pose YAML (region/initial_pose.py); overrides the bag.
    initial_pose_file: ''
    # Subscribe to ``<camera>/image_raw/compressed`` instead.
    compressed: false
    # ``best_effort`` (sensor-data QoS, matches every publisher) or ``reliable``.
    image_reliability: best_effort
    # ``replay`` (queue every set; the player paces on acks) or ``live`` (bounded queue, the oldest set is dropped and counted).
    mode: replay
    # Synchronizer queue per camera (message_filters queue_size).
    queue_size: 10
    # Largest stamp spread inside a frame set (s).
    slop: 0.005
    # Wait for a late camera before tracking without it (s); 0 = never.
    partial_timeout: 0.3
    # Fewest cameras a partial set needs.
    min_cameras: 1
    # Frame sets waiting for the worker in live mode (1: only the newest; an older waiting set is dropped, so the tracker never works through stale ones).
    work_queue_size: 1
    # The lowest effort step live mode goes down to when behind (pipeline/live.py: ``full``, ``render_once``, ``camera_subset``, ``fewer_iterations``, ``no_limb_search``, ``fewest_iterations``); a higher floor keeps accuracy and tracks fewer sets.
    effort_floor: fewest_iterations
    # A camera silent this long is reported stale (s).
    stale_timeout: 1.0
    # Parent frame of the published poses.
    world_frame: world
    # Publish the poses as transforms (tf_topic, and /tf where tf2_msgs is installed); false = /joint_states and /mocap/root_pose only.
    publish_tf: true
    # ``segments``: world -> every segment frame (a flat tree for TF viewers; do not run robot_state_publisher next to it); ``root``: world -> the root segment only, robot_state_publisher with the URDF (export-urdf or /robot_description) turns /joint_states into the other links.
    tf_mode: segments
    # Topic of the TransformStamped poses.
    tf_topic: /mocap/tf
    # Publish the model's URDF on /robot_description and the rig cameras (world -> <camera>_optical) on tf_static_topic (and /tf_static where tf2_msgs is installed), latched, once model and rig are known.
    publish_description: true
    # Topic of the latched TransformStamped camera poses.
    tf_static_topic: /mocap/tf_static
    # Flow-control acks for the player; '' = none.
    ack_topic: /mocap/tracker/ack
    # Send ``ready`` only when every topic of ``wait_for_outputs`` has this many subscribers (so a recorder misses nothing).
    wait_for_output_subscribers: 0
    # Output topics the ``ready`` condition looks at.
    wait_for_outputs: [/joint_states]
    # Period of /diagnostics (s).
    diagnostics_period: 1.0
    # Publish the MarkerArray every N-th frame set; 0 = never.
    marker_every: 1
    # Decode and validate frame sets and acknowledge them without running the core or publishing results (transport benchmark only).
    dry_run: false
    # Keypoint set of ``/<camera>/keypoints`` (geometry_msgs/PolygonStamped, keypoints/message.py; e.g. blazepose33, halpe26); '' = no keypoint input (the node does not subscribe them and tracks as without keypoints). With it, each frame set waits up to keypoint_timeout for its cameras' keypoints, which give keypoint rows (weight keypoint_weight) and re-initialisation.
    keypoint_set: ''
    # Longest wait of a frame set for its keypoint messages (s); sets whose keypoints do not come in time are tracked without them and counted. Also the longest the node's ``ready`` (which starts a flow-controlled replay) waits for every camera's keypoint topic to have a publisher (pipeline.keypoint_input.KeypointPublishersWait).
    keypoint_timeout: 0.3
    # Keypoint map YAML (``keypoints:`` list); '' = the model's own section.
    keypoint_map: ''
    # Lost frame sets in a row whose keypoints disagree with the estimate before the whole body is re-initialised from the keypoints (a full keypoint fit on the core thread: seconds of CPU); 0 = never.
    keypoint_reinit_frames: 2
    # In-process source (pipeline/video_source.py): one per tracked camera, in camera order, a V4L2 index or device, a video file, an image folder or glob, read by the tracker itself (no image topics; only the results cross DDS); empty = subscribe to the image topics. In ``live`` mode files are played at their frame rate and the sets already overdue when the source is behind are skipped unread (counted ``source_sets_skipped``); in ``replay`` every set is tracked.
    sources: []
    # Frame rate of image-folder sources (Hz); videos have their own.
    source_rate: 30.0
    # The in-process source's frames and the rig's cameras are tracked at this factor on the calibrated size, as ``ingest --scale`` makes a bag (the frames resized with ``cv2.INTER_AREA`` on the source's thread, the intrinsics with them: ``Camera.scaled``): e.g. 0.125 tracks 1080x1920 phone videos at 135x240. The frames must still have the calibrated size. 1 = as calibrated. Not with ``keypoint_set`` (keypoint messages are pixels of the detector's images, not of the scaled ones).
    source_scale: 1.0
    # Start the source files again at their end; else stop reading there.
    source_loop: false
    # On SIGINT/SIGTERM, how long the tracker waits for the frame set in progress to be tracked and published before it exits (s; a second signal exits at once). Sets still waiting are dropped and acknowledged as such.
    stop_timeout: 10.0

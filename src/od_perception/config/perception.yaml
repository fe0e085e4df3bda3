# Perception parameters (od_perception.perception_params.PerceptionParams holds the same defaults).
# World frame = robot base frame; metres (_m), degrees (_deg), radians (_rad).
perception_node:
  ros__parameters:
    # Workspace crop (world frame): x within [min, max], |y| <= y_half, z below z_max.
    workspace_x_min_m: 0.40
    workspace_x_max_m: 0.90
    workspace_y_half_m: 0.25
    workspace_z_max_m: 0.50
    # Table: RANSAC plane among points within search_height of the nominal top surface.
    table_top_z_m: 0.02           # nominal table top height
    table_search_height_m: 0.015  # only points this close to the nominal top are plane candidates (the floor is 2 cm lower)
    table_distance_m: 0.004       # RANSAC inlier distance
    table_min_inliers: 200        # fewer inliers (after downsampling) = no table
    table_max_tilt_deg: 10.0      # plane normal at most this far from vertical
    table_margin_m: 0.006         # points higher than this above the plane are object points
    require_table: true           # no table plane -> empty result with a warning
    min_cloud_points: 50          # fewer points in the workspace -> empty result with a warning
    max_cloud_points: 10000000    # a larger cloud is dropped with a warning (before any copy of it)
    max_workspace_points: 400000  # more in the workspace: every k-th kept, with a warning (time bound)
    # Downsampling, normals, smooth segments.
    voxel_m: 0.004                # voxel edge of the downsampled cloud
    normal_neighbours: 24         # k nearest neighbours for normals and surface variation (24: Kinect noise)
    segment_radius_m: 0.01        # neighbours farther apart are never joined
    segment_max_angle_deg: 20.0   # neighbours whose normals differ more are not joined
    segment_max_variation: 0.08   # surface variation above this = edge point (joins nothing)
    # The sensor's noise measured on the table: when the table's RANSAC inliers lie closer to their
    # plane than this (RMS; measured on 12 scenes after 4 mm voxels: Kinect v1 model 1.47-1.61 mm,
    # ideal camera 0.22-0.39 mm) the cloud is treated as low-noise, and normals and segments use the
    # two values below instead: 24 neighbours and 0.08 smooth over the crease between touching
    # objects on a noiseless cloud (ideal camera, 50 scenes: 291/299 identified, 2 false ids, against
    # 298/299 and 0 with 12 and 0.05), while 12 and 0.05 on the Kinect model make most can points
    # edges (267/297 against 296/297).
    low_noise_table_rms_m: 0.0008
    low_noise_normal_neighbours: 12
    low_noise_segment_max_variation: 0.05
    segment_min_points: 15        # smaller segments seed no pose guesses
    # Models and pose guesses.
    model_spacing_m: 0.004        # model surface sample spacing (ICP target, visibility test)
    radius_tolerance_m: 0.006     # RANSAC can fits search radii this far beyond the models'; cans closer in radius are confusable
    length_slack_m: 0.015         # visible extent may exceed a model's size by this
    hypotheses_per_model: 2       # best initial guesses per model refined by ICP each round
    # Scoring and acceptance.
    inlier_distance_m: 0.004      # observed point this close to the model surface = inlier
    explained_distance_m: 0.008   # accepted object claims observed points this close
    visibility_cell_rad: 0.003    # viewing-direction cell of the free-space test
    visibility_tolerance_m: 0.006 # range tolerance of the free-space test
    visibility_slack_cells: 1     # seen-through only when the camera saw farther this many cells around too
                                  # (returns at a silhouette wander by a pixel; 0 for an ideal camera)
    violation_weight: 1.5         # score = inliers - weight * (free-space, below-table, overlap violations)
    unobserved_is_free: false     # no return in a direction = free space (true only for an ideal simulated camera;
                                  # a real or Kinect-modelled sensor has shadows and dropouts)
    unobserved_weight: 1.0        # otherwise a sample without a return that the sensor should have returned
                                  # (lit by the projector, not grazing) costs this share of a violation
    min_inliers: 30               # an object needs at least this many inlier points
    min_elongated_face_fraction: 0.67  # a can or the long box also needs inliers covering this share of
                                  # its smallest face (in voxels): seen less, its position along its length is a guess
    min_fitness: 0.80             # supported / (supported + violating) visible model samples
    max_inlier_rmse_m: 0.003      # RMS inlier distance of an accepted object
    # Leftover clusters: FPFH + RANSAC registration of the unused models before calling them unknown
    # (off: about 0.2 s per cluster and model, and it found nothing the guesses missed in the eval).
    global_registration_fallback: false
    global_registration_iterations: 20000  # RANSAC iterations per (cluster, model) pair
    # Unrecognised clusters.
    unknown_cluster_eps_m: 0.01   # DBSCAN radius over the unexplained points
    unknown_min_points: 40        # smaller unexplained clusters are ignored
    unknown_extend_to_table: true # an unknown box reaches down to the table plane
    unknown_fit_primitives: false # a cluster no model explains is fitted as a box or cylinder and reported
                                  # as an object to pick (primitive_fitting.py); false: an obstacle box only
    # Threads for per-model ranking and per-hypothesis refinement (each open3d call on one thread;
    # the results are bit for bit the same for any number: parallel_work.py). 1 in a process that
    # already keeps every core busy (the benchmark's workers).
    worker_threads: 2
    # Views fused from several cameras (view_fusion.py): a view whose camera pose is older than this
    # at the cloud's stamp is dropped with a warning (its points would land in the wrong place).
    max_camera_pose_age_s: 1.0
    # ... and a view whose cloud was taken more than this before or after the first view's (the
    # table may have changed in between): dropped with a warning.
    max_view_offset_s: 0.5
    # Camera centre (world frame) for normal orientation and the free-space test, used when the
    # caller passes none (default: the simulator's camera, od_grasp_sim CameraParams.eye).
    camera_position_m: [0.25, 0.0, 0.85]
    # Structured-light projector centre (world frame): no return is expected where its light is
    # blocked (default: the simulator's Kinect v1 model, 7.5 cm to the camera's right = world -y).
    projector_position_m: [0.25, -0.075, 0.85]
    # The second camera (od_grasp_sim sim.yaml second_camera, /camera2/depth/points): its centre and
    # its projector's (7.5 cm along its optical x axis = world +x for that pose), world frame.
    second_camera_position_m: [0.65, -0.6, 0.75]
    second_projector_position_m: [0.725, -0.6, 0.75]

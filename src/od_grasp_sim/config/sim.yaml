# od_grasp_sim core parameters (read by od_grasp_sim.sim_config.load_sim_config).
# World frame = robot base frame (x forward, z up). Units in the comments. Every value here
# equals the dataclass default; change a value here to override it.
# Who reads what: sim_node uses every section (world: time step and solver iterations; its seed
# and gui come from sim_node.yaml); od-bench and the graph benchmark on perceived poses, and
# od-perception-eval, use the camera and kinect_v1 sections (od-perception-eval --second-view also
# second_camera). od-bench's and od-scenes' physics, backend and drops stay the defaults (named
# generators: --generator), and od-bag capture uses
# the default camera, so that published figures and bags do not depend on this file.
world:
  time_step_s: 0.004166666666666667  # physics step, s (1/240)
  solver_iterations: 100             # constraint solver iterations per step
  seed: 0                            # seed of BulletWorld.rng
  gui: false                         # pybullet GUI instead of DIRECT (needs a display)

camera:                              # Kinect v1-like depth camera (TinyRenderer)
  width: 640                         # pixels
  height: 480                        # pixels
  fov_vertical_deg: 43.0             # degrees; horizontal about 55 degrees at 4:3
  min_range_m: 0.5                   # m, nearer pixels are invalid
  max_range_m: 4.0                   # m, farther pixels are invalid
  eye: [0.25, 0.0, 0.85]             # m, camera position, world frame (above the robot, behind the table)
  target: [0.65, 0.0, 0.05]          # m, point on the optical axis, world frame (table centre)
  up: [0.0, 0.0, 1.0]                # world direction shown upwards in the image
  model: kinect_v1                   # kinect_v1: the error model below; ideal: rendered depth as it is
  exclude_robot: true                # callers drop the robot's pixels from the cloud
  seed: 0                            # seed of the noise generator

second_camera:                       # a second fixed Kinect v1 for objects the first one cannot see (issue 18)
  enabled: false                     # true: sim_node also publishes /camera2/depth/points (od-perception-eval
                                     # --second-view and od-bench --observe perception_two_views render it anyway)
  eye: [0.65, -0.6, 0.75]            # m, world frame: beside the table on the robot's right, 0.92 m from its centre,
                                     # out of the arm's reach and looking across the first camera's view
  target: [0.65, 0.0, 0.05]          # m, world frame, the table centre (as the first camera)
  up: [0.0, 0.0, 1.0]
  seed_offset: 1                     # its noise generator's seed = camera.seed + this
  # image size, field of view, range, model and noise: those of `camera` and `kinect_v1`

# Kinect v1 error model (od_grasp_sim.depth_noise; used when camera.model is kinect_v1). Sources:
# [N] Nguyen, Izadi, Lovell 2012, Modeling Kinect sensor noise for improved 3D reconstruction and
#     tracking (3DIMPVT); [K] Konolige, Mihelich, Technical description of Kinect calibration (ROS
#     wiki kinect_calibration/technical); [S] Smisek, Jancosek, Pajdla 2011, 3D with Kinect;
#     "ours": our choice, no published figure.
kinect_v1:
  axial_noise: true                  # Gaussian depth noise (sigma below)
  axial_base_m: 0.0012               # m, sigma_z = 1.2 mm + ... [N]
  axial_quadratic_m: 0.0019          # m per m^2, ... + 1.9 mm (z - 0.4 m)^2 [N]
  axial_reference_m: 0.4             # m, the 0.4 of that formula [N]
  axial_angle_m: 0.0001              # m, + 0.1 mm / sqrt(z) theta^2 / (pi/2 - theta)^2 past 60 deg incidence [N]
  lateral_noise: true                # returns displaced across the image
  lateral_base_px: 0.8               # px, sigma_L = 0.8 px + ... [N]
  lateral_angle_px: 0.035            # px, ... + 0.035 px theta / (pi/2 - theta) [N]
  quantisation: true                 # depth from disparity in 1/8-pixel steps
  baseline_m: 0.075                  # m, IR projector to IR camera (projector on the camera's +x side) [K]
  disparity_focal_px: 580.0          # px, Kinect IR camera focal length [K, S]
  disparity_step_px: 0.125           # px, 1/8-pixel disparity: depth step z^2 * 0.125 / (580 * 0.075) = 2.3 mm at 0.9 m [K]
  projector_shadow: true             # no return where the projector's ray is blocked (beside near edges)
  grazing_dropout: true              # returns lost at grazing incidence ...
  grazing_start_deg: 70.0            # deg, ... with probability 0 here ... (ours; [N]: noise rises past 60-70 deg)
  grazing_end_deg: 85.0              # deg, ... rising linearly to 1 here (ours)
  edge_jump_m: 0.01                  # m, a larger depth step between neighbours is a discontinuity (ours)
  edge_dropout_width_px: 2           # px, returns near a discontinuity may be lost ... (ours; 9 x 9 window [K])
  edge_dropout_probability: 0.3      # ... with this probability (ours)
  flying_pixel_probability: 0.2      # a pixel on a discontinuity takes a depth between both sides (ours)

backend:                             # BulletBackend: trajectory following and gripper
  finger_force_n: 30.0               # N, force limit of each finger while closing and holding
  finger_speed_m_s: 0.05             # m/s, finger speed limit
  gripper_timeout_s: 3.0             # s, longest gripper command
  stall_velocity_m_s: 0.002          # m/s, fingers slower than this count as stopped
  stall_time_s: 0.1                  # s, stopped this long = stalled
  closed_width_m: 0.003              # m, below this opening the gripper closed on nothing
  start_tolerance_rad: 0.05          # rad, first trajectory point vs the current joints
  goal_tolerance_rad: 0.01           # rad, final point reached
  max_tracking_error_rad: 0.25       # rad, larger lag aborts the motion (blocked arm)
  goal_timeout_s: 1.0                # s, extra time allowed to reach the final point
  velocity_margin: 1.05              # ratio over the URDF joint speed limits accepted

drop:                                # random drops of Zhao et al. 2021 (generator zhao2021, scene_generation.py)
  drop_height_m: 0.3                 # m, release height
  offset_cm_max: 12                  # cm, x = 0.65 + u, y = u', u and u' whole cm in [-12, 12]
  yaw_step_rad: 0.2617993877991494   # rad, yaw is a random multiple of this (15 degrees)
  side_box_name: dingshuji           # the box laid on its side ...
  side_probability: 0.52             # ... with this probability (13/25)
  fence_inner_m: 0.32                # m, inner side of the square fence
  fence_height_m: 0.30               # m
  settle_per_drop_s: 1.0             # s, longest settle after each drop
  settle_final_s: 2.0                # s, longest settle after removing the fence
  drop_friction: 30.0                # lateral friction of objects and table while dropping (null: catalogue friction throughout)
  keep_region: [0.5, 0.78, 0.14]     # m, accept a scene only with all objects in x 0.5..0.78, |y| <= 0.14
  max_attempts: 20                   # drops tried before returning the last attempt
  rest_check_s: 20.0                 # s, the settled pile is left alone this long ... (null: no check)
  rest_move_m: 0.005                 # m, ... and the drop repeated if an object moves farther ...
  rest_turn_rad: 0.05235987755982989 # rad, ... or turns more (3 degrees)

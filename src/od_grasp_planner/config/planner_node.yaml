# Parameters of planner_node (od_grasp_planner): pass with  --ros-args --params-file <this file>
planner_node:
  ros__parameters:
    object_source: ground_truth   # ground_truth (/od/sim/ground_truth) or perception (/od/objects)
    object_padding_m: 0.0         # collision padding around scene objects, m (a margin for poses known to a few mm)
    transit_clearance_m: 0.005    # margin kept from scene objects on joint-space transits, m
    max_joint_state_age_s: 2.0    # refuse to plan on an older /joint_states, s (0 = no limit)
    max_objects_age_s: 0.0        # refuse to plan on an older objects message, s (0 = no limit)
    input_wait_s: 5.0             # a plan request waits this long for a first objects / joint-state message, s (a restarted planner may take 2-3 s to discover its publishers)
    order_time_limit_s: 0.1       # branch-and-bound budget, s
    planning_check_budget: 20000  # collision checks the joint paths of one trial may spend
    max_trials: 0                 # motion-planning trials per call (0 = every candidate)
    seed: 0                       # OMPL seed
    speed_fraction: 0.5           # fraction of the joint speed limits planned motions are timed at
    carry_speed_fraction: 0.2     # the same for the raise and carry with an object in hand
    predict_falls: true           # OD: reject a feasible pick the fall predictor says makes another object fall
    fall_predictor: ""            # 'package.module:Factory' of the FallPredictor; system.yaml names the simulator's
    publish_markers: true         # /od/markers after each plan
    max_marker_candidates: 300    # candidate arrows drawn at most
    trim_heap_after_plan: true    # malloc_trim after each request: bounds the resident memory

# Parameters of executor_node (od_grasp_planner): pass with  --ros-args --params-file <this file>
executor_node:
  ros__parameters:
    object_source: ground_truth   # ground_truth (/od/sim/ground_truth) or perception (/od/objects)
    object_padding_m: 0.0         # collision padding around scene objects, m (a margin for poses known to a few mm)
    transit_clearance_m: 0.005    # margin kept from scene objects on joint-space transits, m
    server_wait_s: 5.0            # wait this long for a missing server or topic, s
    observe_timeout_s: 5.0        # deadline for a fresh observation after a motion, s
    motion_margin_s: 10.0         # a motion may take 2 x its duration + this, s
    speed_fraction: 0.5           # fraction of the joint speed limits
    lift_m: 0.10                  # lift after closing, m
    order_time_limit_s: 0.1       # branch-and-bound budget, s
    planning_time_limit_s: 1.0    # RRTConnect budget per trial, s
    seed: 0                       # OMPL seed
    planning: service             # plan through /od/plan_clear_table (in process when absent) or in_process

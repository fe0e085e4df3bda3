# Parameters of executor_node (od_grasp_planner): pass with  --ros-args --params-file <this file>
# Planning parameters (margins, speeds, time limits, seed) are planner_node's: it plans every motion.
executor_node:
  ros__parameters:
    object_source: ground_truth   # ground_truth (/od/sim/ground_truth) or perception (/od/objects)
    server_wait_s: 5.0            # wait this long for a missing server or topic, s
    observe_timeout_s: 5.0        # deadline for a fresh observation after a motion, s
    motion_margin_s: 10.0         # a motion may take 2 x its duration + this, s
    stop_wait_s: 5.0              # a motion cancelled or late: wait this long for the robot to end it, s
    lift_m: 0.10                  # lift after closing, m
    plan_timeout_s: 60.0          # deadline for an answer of planner_node's services, s
    replan: always                # always (the paper's loop) or on_change (execute the whole-table plan, replan on change)
    change_tolerance_m: 0.01      # on_change: largest distance of an object from its predicted position, m
    look_again_timeout_s: 30.0    # perception: before stopping with objects left, wait this long for a look with every camera, s (0 = never)

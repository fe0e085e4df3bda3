# Parameters of sim_node (od_grasp_sim): pass with  --ros-args --params-file <this file>
sim_node:
  ros__parameters:
    time_scale: 5.0            # simulated seconds per wall-clock second (1.0 = real time)
    seed: 0                    # world random generator seed
    num_objects: 0             # objects dropped at start-up (0 = wait for /od/sim/reset_scene)
    joint_state_rate_hz: 50.0  # /joint_states rate, Hz
    publish_cloud: true        # /camera/depth/points after each reset and motion (only with subscribers)
    cloud_rate_hz: 0.0         # extra periodic clouds, Hz (0 = none)
    goal_status_grace_s: 0.5   # a reset waits this long for a running clear-table goal's final status, s
    trim_heap_after_capture: true  # malloc_trim after each cloud: bounds the resident memory
    action_result_timeout_s: 10.0  # a finished motion goal (its trajectory) is kept this long for a late result request, s
    gui: false                 # pybullet GUI (needs a display)

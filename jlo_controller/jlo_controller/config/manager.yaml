# Controller manager (`ros2 run jlo_controller manager --ros-args --params-file FILE`).
# Loaded into jlo_controller.manager_node.ManagerParams (validated; a test keeps this file equal
# to the dataclass defaults). Switch with `ros2 run jlo_controller switch <name>`.
/**/jlo_manager:
  ros__parameters:
    controllers: [pd_star, feedback_linearizing]  # node names of the managed controllers
    load: []                        # run these inside the manager: 'type' or 'node_name:type'
    params_files: []                # params files for the in-process controllers
    initial_controller: pd_star     # made active at start ('' = leave states as they are)
    switch_lead_cycles: 50          # the switch cycle is announced this many cycles ahead
    service_timeout_s: 2.0
    switch_timeout_s: 10.0
    max_attempts: 5
    control_rate_hz: 1000.0

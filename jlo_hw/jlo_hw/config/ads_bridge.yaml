# ads_bridge's parameters (defaults; equal to jlo_hw.bridge_params, tested). docs/hardware.md
/**/ads_bridge:
  ros__parameters:
    ads:
      ams_net_id: 127.0.0.1.1.1
      ip_address: 127.0.0.1
      tcp_port: 48898
      ams_port: 851
      symbol_map_file: ''
      request_timeout_s: 0.05
      connect_timeout_s: 3.0
      link_fault_cycles: 3
      plc_heartbeat_timeout_s: 0.1
      reconnect_backoff_s: 0.1
      reconnect_backoff_max_s: 2.0
      phase_lock: true
      read_phase_s: 0.0001
      phase_step_s: 2.0e-05
      phase_probe_s: 0.05
    node:
      mode: realtime
      control_rate_hz: 1000.0
      realtime_max_command_age_cycles: 2
      realtime_busy_wait_s: 0.0002
      realtime_priority: 50
      realtime_cpu: -1
      diagnostics_period_s: 1.0
      max_cycles: 0
      cpu_wakeup_latency_us: 0
    limits:
      velocity_rad_s: 628.0
      acceleration_rad_s2: 24678.0
    drive:
      auto_enable: false
      watchdog_cycles: 100

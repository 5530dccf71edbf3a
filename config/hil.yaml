# ROS 2 parameter file of the HIL node set (used by launch/clutch_hil.launch.py and `clutch-sim hil`).
# Units SI. Keys not declared by a node are rejected at start-up (one-line error, exit code 2).
/**:
  ros__parameters:
    use_sim_time: false

valve_plant:
  ros__parameters:
    config_path: ""              # model YAML; "" = bundled config/valve_clutch.yaml
    plant: ""                    # plant id when config_path is empty ("" = valve_clutch)
    namespace: ""                # topic namespace ("" = the plant's own: clutch, amt, shift)
    initial_inputs: ""           # start at rest for these inputs: "name=value,..." (SI; "" = rest values)
    rate_hz: 1000.0              # plant step rate [Hz]
    supply_Pa: 0.0               # initial supply [Pa]; 0 = model's p_s_nominal (10 bar)
    watchdog_timeout_s: 0.05     # no command for 50 ms -> 0 A safe state
    diagnostics_rate_hz: 2.0
    publish_every: 1             # clutch pressure + applied current every step (1 kHz)
    aux_publish_every: 10        # wall clock: reduced/supply pressure + state every 10 steps (100 Hz)
    stall_policy: catch_up       # wall clock, late wake: catch_up (sub-steps of dt) | freeze (flagged WARN)
    max_catchup_steps: 1000      # catch_up: at most 1 s of physics per stall; the rest is lost and counted
    lockstep: true               # sim time: one step per received command (deterministic closed loop)
    lockstep_timeout_s: 1.0        # re-send the last sample after 1 s (wall) without a command
    duration_s: 0.0              # 0 = run until shut down
    spin_margin_s: 0.00015
    executor: events
    realtime_priority: 0         # wall clock: SCHED_FIFO priority (1-98) on a real-time rig; 0 = normal
    cpu_affinity: [-1]           # wall clock: CPUs to pin the plant to; [-1] = any
    frame_id: clutch
    wait_for_subscribers: 0      # before the first step, wait for this many /clutch/pressure subscribers

tcu_controller:
  ros__parameters:
    transport: ros               # ros | can (clutch_sim_ros.io.can_tcu)
    threshold_A: 0.36            # seed 004 eq. 5 map, plant reference §5 e
    slope_Pa_per_A: 1930000.0    # 19.3 bar/A
    offset_Pa: 0.0
    fast_fill_current_A: 0.95
    fast_fill_time_s: 0.025
    fill_hold_pressure_Pa: 180000.0
    fill_hold_time_s: 0.08
    ramp_time_s: 0.1
    kp_A_per_Pa: 1.0e-07
    ki_A_per_Pa_s: 1.0e-05
    min_current_A: 0.0
    max_current_A: 1.0
    max_target_Pa: 2500000.0
    auto_shift_target_Pa: 0.0    # scripted shift (0 = wait for /clutch/shift_request)
    auto_shift_delay_s: 0.2
    diagnostics_rate_hz: 2.0
    realtime_priority: 0         # SCHED_FIFO priority (1-98) for a virtual TCU sharing a real-time rig
    can_interface: virtual
    can_channel: vcan0
    can_bitrate: 500000
    can_fd: false
    can_cycle_s: 0.001

bench_replay:
  ros__parameters:
    log_path: ""                 # required when the replay node runs
    rate: 1.0
    loop: false
    drive_plant: false
    start_delay_s: 0.0
    wait_for_subscribers: 0
    wait_for_bench_subscribers: 0
    plant: ""                    # plant whose signals the log carries ("" = the config's / valve_clutch)
    config_path: ""
    profile: ""                  # instead of a log: one of the plant's input programmes
    namespace: ""  # hold the first sample until this many bench-pressure readers match
    frame_id: bench

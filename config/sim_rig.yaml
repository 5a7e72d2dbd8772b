# Parameters of the simulated rig: `--ros-args --params-file config/sim_rig.yaml` for each node,
# or `shearpiezo graph up --config config/sim_rig.yaml`. Units are SI (see README, "Node graph").
/**:
  ros__parameters:
    use_sim_time: true          # sim_node publishes /clock; everything else follows it

sim_node:
  ros__parameters:
    use_sim_time: false         # sim_node is the clock
    model_file: beam_model.npz  # in the package's config/ unless an absolute path
    sample_rate_hz: 2000.0
    lockstep: true              # deterministic, as fast as the loop answers (--realtime: 2 kHz)
    lockstep_timeout_s: 1.0     # a slow loop is waited for; each timeout is a deadline miss
    duration_s: 0.0             # 0 = run until stopped
    clock_decimation: 10        # /clock every 10 samples; /daq/sample_clock every sample
    disturbance:                # base acceleration z1'', switchable at runtime
      mode: sine                # off | sine | chirp | noise
      amplitude_m_per_s2: 1.0
      frequency_hz: 0.0         # 0 = the model's first natural frequency
      start_s: 0.0
      stop_s: 0.0               # 0 = never

sensor_acquisition:
  ros__parameters:
    feedback_capacitance_f: 2.2e-8
    feedback_resistance_ohm: 2.0e6
    adc_range_v: 10.0

tip_laser:
  ros__parameters:
    measuring_range_m: 0.01
    resolution_m: 4.0e-7
    noise_rms_m: 4.0e-7
    seed: 1

ppf_controller:
  ros__parameters:
    enabled: false
    gain: 0.3
    damping: 0.3
    frequency_hz: 0.0           # 0 = the model's first natural frequency
    h0: 0.0                     # 0 = the model's H0 (V_s/V_a at low frequency)
    output_limit_v: 200.0

actuator_driver:
  ros__parameters:
    voltage_limit_v: 200.0
    slew_rate_v_per_s: 100000.0
    watchdog_periods: 20
    auto_arm: true              # simulation only: the driver refuses auto_arm on hardware

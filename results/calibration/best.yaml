# stsmc calibrate: the setup nearest the paper's Tables 1–2 (trial 123, distance 0.4438).
# A complete parameter file: `stsmc run --params results/calibration/best.yaml` gives its 12 cells (calibration.json).
run:
  controllers:
  - tsmc
  - esmc
  - hostsmc
  conditions:
  - certain
  - uncertain
simulation:
  duration: 10.0
  control_period: 0.002
  integrator: runge_kutta3
  error_control: false
  max_step: 0.0006821464701441439
  accuracy: 1.0e-06
  divergence:
    max_joint_error: 3.0
    max_torque: 5000.0
  measurement:
    noise_std: 0.0
    quantization: none
    encoder_counts: 1000
  seed: 1513222772
reference:
  profile: sinusoid
  offset:
  - 0.0
  - 0.7853981633974483
  - -1.5707963267948966
  - 0.0
  - 0.7853981633974483
  - 0.0
  amplitude:
  - 0.720993131810869
  - 1.0814896977163035
  - 0.720993131810869
  - 0.0
  - 0.0
  - 0.0
  frequency:
  - 0.1754048338973442
  - 0.1754048338973442
  - 0.1754048338973442
  - 0.1754048338973442
  - 0.1754048338973442
  - 0.1754048338973442
  phase:
  - 0.0
  - 2.6179938779914944
  - 1.0471975511965976
  - 0.0
  - 0.0
  - 0.0
  setpoint:
  - 0.0
  - 0.7853981633974483
  - -1.5707963267948966
  - 0.0
  - 0.7853981633974483
  - 0.0
  initial_error:
  - 0.8708417815565987
  - 0.8708417815565987
  - -0.8708417815565987
  - -0.8708417815565987
  - -0.8708417815565987
  - -0.8708417815565987
conditions:
  certain:
    payload_mass: 0.0
    payload_com:
    - 0.0
    - 0.0
    - 0.0
    payload_inertia:
    - 0.0
    - 0.0
    - 0.0
    link_mass_scale: 1.0
    viscous_friction:
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    coulomb_friction:
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    coulomb_smoothing_velocity: 0.01
    disturbance_amplitude:
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    disturbance_frequency:
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    disturbance_phase:
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
  uncertain:
    payload_mass: 1.3315868450973656
    payload_com:
    - 0.0
    - 0.0
    - 0.05
    payload_inertia:
    - 0.0020838723318953646
    - 0.0020838723318953646
    - 0.0020838723318953646
    link_mass_scale: 1.0746749207795996
    viscous_friction:
    - 9.65194945061301
    - 15.809227548417862
    - 6.623234278179273
    - 0.6856212368366483
    - 0.7105831750709923
    - 0.3594519105745535
    coulomb_friction:
    - 41.10399162588644
    - 22.632157332471884
    - 11.798676138766593
    - 1.4178380917107387
    - 1.1083100576048732
    - 0.5058952815493716
    coulomb_smoothing_velocity: 0.00985325548348317
    disturbance_amplitude:
    - 9.112926264880892
    - 9.112926264880892
    - 4.556463132440446
    - 0.4556463132440446
    - 0.4556463132440446
    - 0.18225852529761785
    disturbance_frequency:
    - 0.5
    - 0.6
    - 0.7
    - 0.8
    - 0.9
    - 1.0
    disturbance_phase:
    - 0.0
    - 0.5
    - 1.0
    - 1.5
    - 2.0
    - 2.5
controllers:
  sliding_slope:
  - 2.2108645920326304
  - 2.2108645920326304
  - 2.2108645920326304
  - 2.2108645920326304
  - 2.2108645920326304
  - 2.2108645920326304
  torque_limit:
  - 400.0
  - 400.0
  - 400.0
  - 400.0
  - 400.0
  - 400.0
  reaching_time: null
  bounds:
    design_condition: uncertain
    horizon: 10.0
    gamma_margin: 1.9512375018329127
    rate_margin: 1.4915352947115694
    sample_period: 0.002
  tsmc:
    gain_margin: 2.8884591503514323
    switching_gain: null
  observer:
    k:
    - 2.0
    - 2.12
    - 1.1
    lipschitz: null
    accuracy_factor: 4.290141140107076
  esmc:
    gain_margin: 55.014298902184365
    switching_gain: null
  hostsmc:
    rule: eq27
    gain_margin: 2.790716503410827
    root_gain: null
    integral_gain: null
  computed_torque:
    bandwidth:
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
    - 2.0
  boundary_layer:
    gain_margin: 1.0
    layer_width: 1.0
report:
  chattering_cutoff_hz: 10.0
  reaching_band: 0.01
  steady_state_from_s: 1.0
sweep:
  seed: 2018
  scenarios: 512
  duration: 10.0
  controllers:
  - tsmc
  - esmc
  - hostsmc
  conditions:
  - certain
  - uncertain
  torque_limit_sets:
  - name: script_400
    limits:
    - 400.0
    - 400.0
    - 400.0
    - 400.0
    - 400.0
    - 400.0
    citation: '|τ_i| ≤ 400 N·m of the public script reproducing M. Van et al.''s papers
      (SPEC §3)'
  factors:
    initial_error:
      distribution: log_uniform
      low: 0.01
      high: 1.0
    reference_family:
      distribution: choice
      values:
      - sinusoid
      - van_script
      - setpoint
    amplitude_scale:
      distribution: uniform
      low: 0.25
      high: 1.0
    reference_frequency:
      distribution: log_uniform
      low: 0.05
      high: 0.5
    payload_mass:
      distribution: uniform
      low: 0.0
      high: 5.0
    payload_radius:
      distribution: uniform
      low: 0.02
      high: 0.1
    link_mass_scale:
      distribution: uniform
      low: 0.8
      high: 1.3
    friction_scale:
      distribution: uniform
      low: 0.0
      high: 2.0
    coulomb_smoothing_velocity:
      distribution: log_uniform
      low: 0.005
      high: 0.1
    disturbance_scale:
      distribution: uniform
      low: 0.0
      high: 3.0
    control_period:
      distribution: choice
      values:
      - 0.0005
      - 0.001
      - 0.002
    noise_std:
      distribution: choice
      values:
      - 0.0
      - 1.0e-05
      - 0.0001
    quantization:
      distribution: choice
      values:
      - none
      - encoder
    torque_limit:
      distribution: choice
      values:
      - none
      - script_400
    sliding_slope:
      distribution: log_uniform
      low: 2.0
      high: 50.0
    gamma_margin:
      distribution: uniform
      low: 1.0
      high: 3.0
    rate_margin:
      distribution: uniform
      low: 1.0
      high: 3.0
    tsmc_gain_margin:
      distribution: uniform
      low: 1.0
      high: 5.0
    esmc_gain_margin:
      distribution: log_uniform
      low: 1.0
      high: 100.0
    hostsmc_gain_margin:
      distribution: uniform
      low: 1.0
      high: 5.0
    observer_accuracy:
      distribution: log_uniform
      low: 1.0
      high: 20.0
    hostsmc_rule:
      distribution: choice
      values:
      - moreno_osorio
      - eq27
    reaching_time: null
    computed_torque_bandwidth:
      distribution: log_uniform
      low: 2.0
      high: 50.0
    boundary_layer_gain_margin:
      distribution: uniform
      low: 1.0
      high: 5.0
    boundary_layer_width:
      distribution: log_uniform
      low: 1.0
      high: 100.0
tune:
  seed: 2026
  trials: 48
  batch: 8
  duration: 10.0
  default_setup: true
  scenarios:
  - 9
  - 110
  - 105
  - 82
  - 65
  controllers:
  - tsmc
  - esmc
  - hostsmc
  - computed_torque
  - boundary_layer
calibrate:
  seed: 1729
  trials: 300
  batch: 12
  sampler: cmaes
  duration: 10.0
  warm_start: 12
  cmaes_sigma: 0.1
  fixed: {}
  near_distance: 0.5
  around: 32
  around_radius: 0.05
infer:
  seed: 2013
  population: 128
  max_generations: 10
  budget_runs: 10800
  minimum_epsilon: 0.22
  epsilon_drop: 0.05
  epsilon_quantile: 0.5
  duration: 5.0
  fixed: {}
  priors:
    sliding_slope:
      distribution: log_uniform
      low: 0.1
      high: 50.0
    tsmc_sliding_slope:
      distribution: log_uniform
      low: 0.1
      high: 50.0
    esmc_sliding_slope:
      distribution: log_uniform
      low: 0.1
      high: 50.0
    hostsmc_sliding_slope:
      distribution: log_uniform
      low: 0.1
      high: 50.0
    control_period:
      distribution: choice
      values:
      - 0.0005
      - 0.001
      - 0.002
      - 0.005
      - 0.01
      - 0.02
    duration:
      distribution: log_uniform
      low: 2.0
      high: 20.0
    computation_delay:
      distribution: choice
      values:
      - 0
      - 1
      - 2
    actuator_lag:
      distribution: uniform
      low: 0.0
      high: 0.02
  versus:
  - computed_torque
  - boundary_layer

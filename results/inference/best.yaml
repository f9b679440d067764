# stsmc infer: the posterior's setup nearest the paper's Tables 1–2 (particle 90007930, distance 0.1027).
# A complete parameter file: `stsmc run --params` on this file gives its 12 cells (inference.json).
run:
  controllers:
  - tsmc
  - esmc
  - hostsmc
  conditions:
  - certain
  - uncertain
simulation:
  duration: 4.878038763601577
  control_period: 0.02
  integrator: runge_kutta3
  error_control: false
  max_step: 0.001
  accuracy: 1.0e-06
  divergence:
    max_joint_error: 3.0
    max_torque: 5000.0
  measurement:
    noise_std: 0.0001
    quantization: none
    encoder_counts: 1000
  seed: 1513222772
  computation_delay: 2
  actuator_lag: 0.005141180971283377
reference:
  profile: setpoint
  offset:
  - 0.0
  - 0.7853981633974483
  - -1.5707963267948966
  - 0.0
  - 0.7853981633974483
  - 0.0
  amplitude:
  - 0.5
  - 0.4
  - 0.4
  - 0.5
  - 0.4
  - 0.5
  frequency:
  - 0.16666666666666666
  - 0.16666666666666666
  - 0.16666666666666666
  - 0.16666666666666666
  - 0.16666666666666666
  - 0.16666666666666666
  phase:
  - 1.5707963267948966
  - -1.5707963267948966
  - 1.5707963267948966
  - -1.5707963267948966
  - 1.5707963267948966
  - -1.5707963267948966
  setpoint:
  - 0.0
  - 0.7853981633974483
  - -1.5707963267948966
  - 0.0
  - 0.7853981633974483
  - 0.0
  initial_error:
  - 0.08254334256182853
  - -0.08254334256182853
  - 0.08254334256182853
  - -0.08254334256182853
  - 0.08254334256182853
  - -0.08254334256182853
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
    payload_mass: 0.33798963120466735
    payload_com:
    - 0.0
    - 0.0
    - 0.05
    payload_inertia:
    - 0.0009208266638394527
    - 0.0009208266638394527
    - 0.0009208266638394527
    link_mass_scale: 1.0361642521083385
    viscous_friction:
    - 0.3986288580988254
    - 0.6529265779204899
    - 0.2735418715919526
    - 0.028316394747709667
    - 0.029347331449689387
    - 0.014845488508507981
    coulomb_friction:
    - 1.6976091025932736
    - 0.9347159431282802
    - 0.4872894144690814
    - 0.05855720467244815
    - 0.04577358956789961
    - 0.020893650493455675
    coulomb_smoothing_velocity: 0.057047015534984875
    disturbance_amplitude:
    - 5.595344322094084
    - 5.595344322094084
    - 2.797672161047042
    - 0.2797672161047042
    - 0.2797672161047042
    - 0.11190688644188168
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
  - 1.692938496574287
  - 1.692938496574287
  - 1.692938496574287
  - 1.692938496574287
  - 1.692938496574287
  - 1.692938496574287
  torque_limit: null
  reaching_time: null
  bounds:
    design_condition: uncertain
    horizon: 10.0
    gamma_margin: 2.436010670734059
    rate_margin: 2.270784304336026
    sample_period: 0.002
  tsmc:
    gain_margin: 3.07481654457351
    switching_gain: null
    sliding_slope:
    - 0.46520577391283124
    - 0.46520577391283124
    - 0.46520577391283124
    - 0.46520577391283124
    - 0.46520577391283124
    - 0.46520577391283124
  observer:
    k:
    - 2.0
    - 2.12
    - 1.1
    lipschitz: null
    accuracy_factor: 5.780273667927577
  esmc:
    gain_margin: 14.927681098559958
    switching_gain: null
    sliding_slope:
    - 1.8963014757358523
    - 1.8963014757358523
    - 1.8963014757358523
    - 1.8963014757358523
    - 1.8963014757358523
    - 1.8963014757358523
  hostsmc:
    rule: moreno_osorio
    gain_margin: 2.113854276919849
    root_gain: null
    integral_gain: null
    sliding_slope:
    - 0.8029229827678327
    - 0.8029229827678327
    - 0.8029229827678327
    - 0.8029229827678327
    - 0.8029229827678327
    - 0.8029229827678327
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
  duration: 5.0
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
      - 0.005
      - 0.01
      - 0.02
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
      low: 0.1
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
tune:
  seed: 2026
  trials: 64
  batch: 8
  duration: 10.0
  default_setup: true
  scenarios:
  - 9
  - 110
  - 105
  - 82
  - 65
  - 0
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 10
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  - 21
  - 22
  - 23
  - 24
  - 25
  - 26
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
  warm_start: 0
  cmaes_sigma: 0.1
  fixed: {}
  near_distance: 0.5
  around: 32
  around_radius: 0.05
  space: infer
infer:
  seed: 2013
  population: 128
  max_generations: 9
  budget_runs: 360000
  minimum_epsilon: 0.35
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
  move_sweeps: 100
  move_share: 0.99
  move_step: 0.3

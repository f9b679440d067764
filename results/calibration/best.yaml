# stsmc calibrate: the setup nearest the paper's Tables 1–2 (trial 208, distance 0.1762).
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
  duration: 10.184501392231741
  control_period: 0.005
  integrator: runge_kutta3
  error_control: false
  max_step: 0.001
  accuracy: 1.0e-06
  divergence:
    max_joint_error: 3.0
    max_torque: 5000.0
  measurement:
    noise_std: 0.0
    quantization: encoder
    encoder_counts: 1000
  seed: 1513222772
  computation_delay: 1
  actuator_lag: 0.012763823302536274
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
  - 0.6315315663633128
  - 0.9472973495449691
  - 0.6315315663633128
  - 0.0
  - 0.0
  - 0.0
  frequency:
  - 0.31825595602171614
  - 0.31825595602171614
  - 0.31825595602171614
  - 0.31825595602171614
  - 0.31825595602171614
  - 0.31825595602171614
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
  - -0.08045468499368394
  - 0.08045468499368394
  - 0.08045468499368394
  - 0.08045468499368394
  - -0.08045468499368394
  - -0.08045468499368394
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
    payload_mass: 3.9984540028948574
    payload_com:
    - 0.0
    - 0.0
    - 0.05
    payload_inertia:
    - 0.010357290004590432
    - 0.010357290004590432
    - 0.010357290004590432
    link_mass_scale: 1.052098057602017
    viscous_friction:
    - 2.1370892483444046
    - 3.5004048033227315
    - 1.4664853807604707
    - 0.15180702936515425
    - 0.1573339843177691
    - 0.07958815131765369
    coulomb_friction:
    - 9.101052488639102
    - 5.0111058237041215
    - 2.6124073742692806
    - 0.3139310413085229
    - 0.2453967998960989
    - 0.11201295370632741
    coulomb_smoothing_velocity: 0.030564128832404974
    disturbance_amplitude:
    - 8.994042621994623
    - 8.994042621994623
    - 4.497021310997312
    - 0.4497021310997311
    - 0.4497021310997311
    - 0.17988085243989246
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
  - 15.930401772275534
  - 15.930401772275534
  - 15.930401772275534
  - 15.930401772275534
  - 15.930401772275534
  - 15.930401772275534
  torque_limit: null
  reaching_time: null
  bounds:
    design_condition: uncertain
    horizon: 10.184501392231741
    gamma_margin: 2.045642640172514
    rate_margin: 1.4424260541787355
    sample_period: 0.002
  tsmc:
    gain_margin: 4.220631168397395
    switching_gain: null
    sliding_slope:
    - 1.017918671194467
    - 1.017918671194467
    - 1.017918671194467
    - 1.017918671194467
    - 1.017918671194467
    - 1.017918671194467
  observer:
    k:
    - 2.0
    - 2.12
    - 1.1
    lipschitz: null
    accuracy_factor: 3.5975983843988373
  esmc:
    gain_margin: 7.846436056816873
    switching_gain: null
    sliding_slope:
    - 0.5280786215589712
    - 0.5280786215589712
    - 0.5280786215589712
    - 0.5280786215589712
    - 0.5280786215589712
    - 0.5280786215589712
  hostsmc:
    rule: moreno_osorio
    gain_margin: 2.485319152551665
    root_gain: null
    integral_gain: null
    sliding_slope:
    - 1.0215580943477038
    - 1.0215580943477038
    - 1.0215580943477038
    - 1.0215580943477038
    - 1.0215580943477038
    - 1.0215580943477038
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

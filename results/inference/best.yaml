# stsmc infer: the posterior's setup nearest the paper's Tables 1–2 (particle 80006184, distance 0.1466).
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
  duration: 2.006046994663946
  control_period: 0.01
  integrator: runge_kutta3
  error_control: false
  max_step: 0.001
  accuracy: 1.0e-06
  divergence:
    max_joint_error: 3.0
    max_torque: 5000.0
  measurement:
    noise_std: 1.0e-05
    quantization: encoder
    encoder_counts: 1000
  seed: 1513222772
  computation_delay: 1
  actuator_lag: 0.017733364170739955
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
  - 0.8111175700885915
  - 1.2166763551328872
  - 0.8111175700885915
  - 0.0
  - 0.0
  - 0.0
  frequency:
  - 0.08136869579553943
  - 0.08136869579553943
  - 0.08136869579553943
  - 0.08136869579553943
  - 0.08136869579553943
  - 0.08136869579553943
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
  - 0.06576352403624355
  - 0.06576352403624355
  - -0.06576352403624355
  - -0.06576352403624355
  - 0.06576352403624355
  - -0.06576352403624355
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
    payload_mass: 4.017547460700842
    payload_com:
    - 0.0
    - 0.0
    - 0.05
    payload_inertia:
    - 0.013598248983914301
    - 0.013598248983914301
    - 0.013598248983914301
    link_mass_scale: 1.1714508107469843
    viscous_friction:
    - 0.579990426849264
    - 0.9499843198393119
    - 0.39799343083794325
    - 0.0411993199761891
    - 0.042699295218040646
    - 0.02159964348266225
    coulomb_friction:
    - 2.4699592315822105
    - 1.3599775526120674
    - 0.7089882976484969
    - 0.08519859373716775
    - 0.0665989007382086
    - 0.030399498234857977
    coulomb_smoothing_velocity: 0.006170299289363904
    disturbance_amplitude:
    - 9.688809099346953
    - 9.688809099346953
    - 4.8444045496734764
    - 0.48444045496734767
    - 0.48444045496734767
    - 0.19377618198693908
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
  - 17.802014501187493
  - 17.802014501187493
  - 17.802014501187493
  - 17.802014501187493
  - 17.802014501187493
  - 17.802014501187493
  torque_limit: null
  reaching_time: null
  bounds:
    design_condition: uncertain
    horizon: 10.0
    gamma_margin: 2.919646426745585
    rate_margin: 1.7433576087554556
    sample_period: 0.002
  tsmc:
    gain_margin: 2.22134951574425
    switching_gain: null
    sliding_slope:
    - 0.8034887785564994
    - 0.8034887785564994
    - 0.8034887785564994
    - 0.8034887785564994
    - 0.8034887785564994
    - 0.8034887785564994
  observer:
    k:
    - 2.0
    - 2.12
    - 1.1
    lipschitz: null
    accuracy_factor: 3.90211696296844
  esmc:
    gain_margin: 58.97324234743745
    switching_gain: null
    sliding_slope:
    - 12.91750056036348
    - 12.91750056036348
    - 12.91750056036348
    - 12.91750056036348
    - 12.91750056036348
    - 12.91750056036348
  hostsmc:
    rule: moreno_osorio
    gain_margin: 4.978578728731124
    root_gain: null
    integral_gain: null
    sliding_slope:
    - 24.226837086199744
    - 24.226837086199744
    - 24.226837086199744
    - 24.226837086199744
    - 24.226837086199744
    - 24.226837086199744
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

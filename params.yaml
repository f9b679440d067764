# stsmc parameters — the one file behind `stsmc run`, `stsmc report` and `dvc repro`.
# Units are given per key. Sections: run (what to run), simulation / reference / conditions /
# controllers (read by the simulate stages), report (read by the report stage).
# The paper (Robotics 2018, 7(1)) publishes no reference, duration, Ts or gains: the values
# below are this project's choices (method §3), and every gain comes from a rule (method §4).

run:
  # default set of `stsmc run` and `stsmc reproduce`: the paper's three (its tables) and the
  # two textbook baselines (method §11) — exactly dvc.yaml's simulate matrix, so the README's
  # main job and `dvc repro` make the same committed results (a test keeps the two equal);
  # add any registered plugin (README "Add your controller")
  controllers: [tsmc, esmc, hostsmc, computed_torque, boundary_layer]
  conditions: [certain, uncertain]

simulation:
  duration: 10.0          # s
  control_period: 0.001   # s, Ts: controllers and observer are updated every Ts (zero-order hold)
  # Fixed-step RK3 at 1 ms: against error-controlled RK3 at 1e-9 it is within 1e-6 rad over the
  # start-up (where tanh(q̇/v_s) is stiffest) and within 1e-5 (relative) on the RMS error, for
  # ~15 % more time than RK2, whose start-up error is 5e-4 rad (benchmarks/, docs/method.md).
  integrator: runge_kutta3  # Drake integrator for the continuous plant
  error_control: false    # -, false: fixed steps of max_step; true: variable steps to `accuracy`
  max_step: 0.001         # s, the integrator's step (and never past a control instant)
  accuracy: 1.0e-6        # -, target accuracy (used by error-controlled integrators only)
  divergence:
    max_joint_error: 3.0  # rad, |q − q_d| beyond this is a diverged run
    max_torque: 5000.0    # N·m, |τ| beyond this is a diverged run
  measurement:            # what the controllers measure of q (method §2; off in the paper's conditions)
    noise_std: 0.0        # rad, σ of Gaussian noise added to each measured q_i (seeded by `seed`)
    quantization: none    # none, or encoder: q_i rounded to 2π/(encoder_counts·|G_i|) (G: gear ratio)
    encoder_counts: 1000  # counts per motor revolution: the PUMA 560's incremental encoders (method §7)
  seed: 0                 # -, seeds the measurement noise (none in the paper's conditions)
  # Optional, off here (method §13; absent = the neutral value, which leaves every hash as it was):
  # computation_delay: 0  # samples (0–2), τ_k applied over [t_{k+d}, t_{k+d+1}) (Drake DiscreteTimeDelay)
  # actuator_lag: 0.0     # s, first-order lag on the applied torque: 0, or 1e-4–0.1 with max_step ≤ 1.25·lag

reference:
  # q_d,i(t) = offset_i + amplitude_i sin(2π frequency_i t + phase_i): smooth (C∞), analytic
  # q̇_d, q̈_d, all six joints moving inside their limits. ω = π/3 rad/s as in a public MATLAB
  # script reproducing papers of M. Van et al. (a related Ulsan lab the paper cites, not the
  # paper's authors; method §3), centred on a reachable pose instead of its out-of-limit one.
  # Phases ±π/2 start every joint at a turning point (q̇_d(0) = 0), so the robot, at rest at
  # t = 0, is offset from the reference only in position (initial_error): a clean reaching phase.
  profile: sinusoid
  offset: [0.0, 0.7853981633974483, -1.5707963267948966, 0.0, 0.7853981633974483, 0.0]  # rad (0, π/4, −π/2, 0, π/4, 0)
  amplitude: [0.5, 0.4, 0.4, 0.5, 0.4, 0.5]                 # rad
  frequency: [0.16666666666666666, 0.16666666666666666, 0.16666666666666666, 0.16666666666666666, 0.16666666666666666, 0.16666666666666666]  # Hz, 1/6 (ω = π/3 rad/s)
  phase: [1.5707963267948966, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966]  # rad, ±π/2
  setpoint: [0.0, 0.7853981633974483, -1.5707963267948966, 0.0, 0.7853981633974483, 0.0]  # rad, used when profile: setpoint
  initial_error: [0.05, -0.05, 0.05, 0.1, -0.1, 0.1]        # rad, q(0) − q_d(0)

conditions:
  certain:                # true plant = nominal model: λ = 0
    payload_mass: 0.0
    payload_com: [0.0, 0.0, 0.0]
    payload_inertia: [0.0, 0.0, 0.0]
    link_mass_scale: 1.0
    viscous_friction: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    coulomb_friction: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    coulomb_smoothing_velocity: 0.01
    disturbance_amplitude: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    disturbance_frequency: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    disturbance_phase: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  uncertain:
    payload_mass: 2.0                  # kg at the flange (PUMA 560 rated ≈ 2.5 kg)
    payload_com: [0.0, 0.0, 0.05]      # m, in the link-6 frame
    payload_inertia: [0.002, 0.002, 0.002]  # kg·m², about its COM: a solid sphere, r = 5 cm (0.4·m·r²)
    link_mass_scale: 1.1               # -, +10 % on link 2–6 masses and inertias (parameter error Δ)
    # link-side friction from Corke's Puma560 motor-side B, Tc⁺ and G: B·G², Tc⁺·|G|
    viscous_friction: [5.80, 9.50, 3.98, 0.412, 0.427, 0.216]   # N·m·s/rad
    coulomb_friction: [24.7, 13.6, 7.09, 0.852, 0.666, 0.304]   # N·m
    coulomb_smoothing_velocity: 0.01   # rad/s, smooth sign tanh(q̇ / v_s)
    # bounded, time-varying external disturbance τ_d,i(t) = A_i sin(2π f_i t + φ_i)
    disturbance_amplitude: [10.0, 10.0, 5.0, 0.5, 0.5, 0.2]     # N·m
    disturbance_frequency: [0.5, 0.6, 0.7, 0.8, 0.9, 1.0]       # Hz
    disturbance_phase: [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]           # rad

controllers:
  sliding_slope: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]   # 1/s, α in S = α e + ė, shared by all three
  # (optional, method §13: controllers.tsmc / esmc / hostsmc.sliding_slope [1/s] give one its own α; null = this)
  torque_limit: null          # N·m per joint; null = no saturation (the paper's conditions)
  reaching_time: null         # s; null = the paper's rules only. A number raises every switching
                              # gain so |S(0)| is reached within it (same target for all three)
  bounds:                     # Γ and L from λ along the reference in the design condition
    design_condition: uncertain
    horizon: 10.0             # s, λ sampled over [0, horizon], whatever a run's duration
    gamma_margin: 1.5         # -, Γ = 1.5 · max_t |λ_i|   (the closed loop leaves the reference)
    rate_margin: 1.5          # -, L = 1.5 · max_t |λ̇_i|
    sample_period: 0.002      # s: ~9 samples across a velocity reversal of tanh(q̇/v_s) (≈ v_s/|q̈_d| = 18 ms); 1 ms changes L by < 0.3 %
  tsmc:
    gain_margin: 1.1          # -, K_ω = 1.1 · Γ (eq. 8: K_ω ≥ Γ)
    switching_gain: null      # rad/s², explicit K_ω overrides the rule
  observer:
    k: [2.0, 2.12, 1.1]       # -, Levant's non-recursive gains (method §4)
    lipschitz: null           # rad/s³, explicit L overrides the bound
    accuracy_factor: 6.0      # -, μ in δ = μ·L·Ts ≥ |λ − λ̂| (Levant 2003 sampling accuracy; μ measured, see gains.py)
  esmc:
    gain_margin: 1.1          # -, K_B = 1.1 · δ (eq. 13: K_B ≥ ‖Δα‖)
    switching_gain: null      # rad/s², explicit K_B overrides the rule
  hostsmc:
    # moreno_osorio: K_C = 1.5√C, K = 1.1C for a perturbation λ − λ̂ whose rate is bounded by
    # C = (1 + k₃)L (method §4's alternative). eq27 is the paper's rule, but eq. 27 (Moreno–Osorio
    # 2008) is for a perturbation bounded by δ|S|^½, which vanishes on the surface; ours does not,
    # and eq. 27 with δ = |λ − λ̂| gives K < C and a 20–40 Hz limit cycle (docs/method.md).
    rule: moreno_osorio       # moreno_osorio or eq27
    gain_margin: 1.0          # -, moreno_osorio: C = margin·(1 + k₃)L (≥ 1); eq27: on its strict inequalities (> 1)
    root_gain: null        # explicit K_C overrides the rule
    integral_gain: null       # explicit K overrides the rule
  # The two textbook baselines (method §11), beside the paper's three; no observer, x̂₂ the
  # backward difference like TSMC. Not in the paper's tables (`stsmc reproduce` runs the three).
  computed_torque:
    # τ = M₀(q)(q̈_d − K_d(x̂₂ − q̇_d) − K_p e) + C₀x̂₂ + g₀ with K_p = ω², K_d = 2ζω, ζ = 1: on the
    # exact model ë + 2ωė + ω²e = 0, a critically damped double pole at −ω. ω = 10 rad/s = α, the
    # sliding surfaces' rate (on S = 0, ė = −αe): the same error bandwidth as the paper's three,
    # so a difference is robustness, not a faster loop. ω is a design factor (sweep, tune).
    bandwidth: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]   # rad/s, ω per joint
  boundary_layer:
    # τ = U_eq − M₀ K_ω sat(S/φ): TSMC with sgn S replaced by sat(S/φ) (Slotine & Li §7.2).
    gain_margin: 1.1          # -, K_ω = 1.1 · Γ, TSMC's rule and margin (eq. 8: K_ω ≥ Γ)
    # φ_i = layer_width · K_ω,i · Ts [rad/s]: in the layer S_{k+1} ≈ (1 − K_ω·Ts/φ) S_k, so
    # layer_width ≥ 1 is the thinnest layer whose sampled loop does not overshoot (below ½ it is
    # unstable and chatters like sgn). 2 places that loop's pole at ½; the layer's width in e is
    # φ/α = 2·K_ω·Ts/α (e.g. 2·1.1·Γ·1 ms/10 ≈ 0.2 mrad per 1 rad/s² of Γ).
    layer_width: 2.0          # -, φ = layer_width · K_ω · Ts

report:
  # The task's own content is ≤ 1 Hz (reference 1/6 Hz, disturbance ≤ 1 Hz); 10 Hz keeps it out
  # of the chattering share without hiding a 20–40 Hz limit cycle, as 50 Hz would.
  chattering_cutoff_hz: 10.0  # Hz, torque power above it counts as chattering
  reaching_band: 0.01         # rad/s, |S_i| ≤ band for all joints counts as on the surface
  # The paper's errors are whole-run means, dominated by the reaching phase from the initial
  # offset; the same errors from this time on show the tracking that follows.
  steady_state_from_s: 1.0    # s

sweep:
  # `stsmc sweep`: the paper's unknowns (method §7) as a scenario space. Scenario i is the i-th
  # point of a scrambled Sobol sequence (seed) plus its own SeedSequence(seed, i) for the
  # initial error's signs and the measurement noise; each scenario runs every controller ×
  # condition below on the same reference and initial error, gains by the rules for its
  # uncertain plant. A factor is a fixed value, {distribution: uniform | log_uniform, low, high}
  # or {distribution: choice, values: [...]}. Scales act on conditions.uncertain above.
  seed: 2018                # -, Sobol scrambling and the scenarios' SeedSequence
  scenarios: 512            # -, N: ±4.4 % at 95 % for a share near ½ (exact: [45.6, 54.4] %); raise it on a cluster
  duration: 10.0            # s, simulated time of every run
  # the paper's three and the two textbook baselines (method §11; any registered controller may be
  # added). The baselines' design factors span a second Sobol sequence (pipeline/studies/
  # scenarios.py), so the scenarios, and the paper's three's rows, are those of a sweep without them.
  controllers: [tsmc, esmc, hostsmc, computed_torque, boundary_layer]
  conditions: [certain, uncertain]
  torque_limit_sets:
    - name: script_400
      limits: [400.0, 400.0, 400.0, 400.0, 400.0, 400.0]   # N·m
      citation: "|τ_i| ≤ 400 N·m of the public script reproducing M. Van et al.'s papers (SPEC §3)"
  factors:
    initial_error: {distribution: log_uniform, low: 0.01, high: 1.0}         # rad, per joint; random signs
    reference_family: {distribution: choice, values: [sinusoid, van_script, setpoint]}
    amplitude_scale: {distribution: uniform, low: 0.25, high: 1.0}           # -, van_script leaves j2's limit above 1.05
    reference_frequency: {distribution: log_uniform, low: 0.05, high: 0.5}   # Hz
    payload_mass: {distribution: uniform, low: 0.0, high: 5.0}               # kg (PUMA 560 rated ≈ 2.5 kg)
    payload_radius: {distribution: uniform, low: 0.02, high: 0.1}            # m, solid sphere: I = 0.4·m·r²
    link_mass_scale: {distribution: uniform, low: 0.8, high: 1.3}            # -, links 2–6
    friction_scale: {distribution: uniform, low: 0.0, high: 2.0}             # -, × the toolbox's friction
    # method §7 suggests 0.001–0.1 rad/s; below ≈ 0.005 the tanh's stiffness needs integration steps
    # down to 0.06 ms (pipeline/studies/scenarios.py), 5–15× the plant's cost, for a friction law that
    # differs from a sign function only within |q̇| < v_s: left out of the default, not of the code.
    coulomb_smoothing_velocity: {distribution: log_uniform, low: 0.005, high: 0.1}  # rad/s
    disturbance_scale: {distribution: uniform, low: 0.0, high: 3.0}          # -, × τ_d's amplitudes
    control_period: {distribution: choice, values: [0.0005, 0.001, 0.002]}   # s, Ts
    noise_std: {distribution: choice, values: [0.0, 1.0e-5, 1.0e-4]}         # rad, σ on measured q
    quantization: {distribution: choice, values: [none, encoder]}            # measured q
    torque_limit: {distribution: choice, values: [none, script_400]}         # applied τ
    # design factors (method §9): the margins above the rules' lower bounds, α and μ, sampled with
    # the setup so that "what decides a claim" can name a design choice as well as a setup
    sliding_slope: {distribution: log_uniform, low: 2.0, high: 50.0}         # 1/s, α (one for all three)
    gamma_margin: {distribution: uniform, low: 1.0, high: 3.0}               # -, Γ = m·max|λ|
    rate_margin: {distribution: uniform, low: 1.0, high: 3.0}                # -, L = m·max|λ̇|
    tsmc_gain_margin: {distribution: uniform, low: 1.0, high: 5.0}           # -, K_ω = m·Γ
    esmc_gain_margin: {distribution: log_uniform, low: 1.0, high: 100.0}     # -, K_B = m·δ (δ ∝ Ts: tiny)
    hostsmc_gain_margin: {distribution: uniform, low: 1.0, high: 5.0}        # -, C = m·(1 + k₃)L
    observer_accuracy: {distribution: log_uniform, low: 1.0, high: 20.0}     # -, μ in δ = μ·L·Ts
    hostsmc_rule: {distribution: choice, values: [moreno_osorio, eq27]}      # eq27: see docs/method.md
    reaching_time: null                                                      # s, or null: the rules only
    # the baselines' design factors (method §11)
    computed_torque_bandwidth: {distribution: log_uniform, low: 2.0, high: 50.0}   # rad/s, ω (α's range)
    boundary_layer_gain_margin: {distribution: uniform, low: 1.0, high: 5.0}       # -, K_ω = m·Γ (TSMC's range)
    boundary_layer_width: {distribution: log_uniform, low: 1.0, high: 100.0}       # -, φ = w·K_ω·Ts
    # optional factors (method §13), none in this committed space (absent: the file's own value):
    # duration (s, simulation.duration), computation_delay (samples: a value or a choice),
    # actuator_lag (s; a draw below 1e-4 is no lag), tsmc_sliding_slope / esmc_sliding_slope /
    # hostsmc_sliding_slope (1/s, a controller's own α; null = sliding_slope above)

tune:
  # `stsmc tune` (method §9): is it the controller or the tuning? For each setup, each controller's
  # own design factors (sweep.factors' ranges: α, its margins, μ, HOSTSMC's rule) are searched
  # with the same budget, the same seeded sampler (Optuna's multi-objective TPE) and the same two
  # objectives on the uncertain condition: RMS e_p (whole run) and τ total variation.
  seed: 2026              # -, seeds every search (with its setup, controller and batch)
  trials: 64              # -, T per controller and setup; raise it on a cluster
  batch: 8                # -, trials asked together and told in trial order (any number of workers)
  duration: 10.0          # s, simulated time of every run
  default_setup: true     # -, the setup of this file (reference, conditions, Ts above)
  # -, sweep scenario indices: the five of the N = 128 sweep nearest to the paper, then the sweep's
  # first Sobol points (a sample of the whole scenario space, not only near the paper): with the
  # default setup 32 setups: a share near ½ within ±18 % at 95 % (exact: [32, 68] %; 6 setups: ±37 %)
  scenarios: [9, 110, 105, 82, 65, 0, 1, 2, 3, 4, 5, 6, 7, 8, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26]
  controllers: [tsmc, esmc, hostsmc, computed_torque, boundary_layer]  # the baselines too (method §11)

calibrate:
  seed: 1729              # -, seeds the sampler (with the batch), the noise of every trial and the samples around the best
  trials: 300             # -, T: setups the search evaluates (the warm start included); raise it on a cluster
  batch: 12               # -, trials asked together, told in trial order (CMA-ES: its population)
  sampler: cmaes          # -, tpe or cmaes (Optuna): CMA-ES found the lower distance on the same budget (docs/method.md)
  duration: 10.0          # s, simulated time of every run (the sweep's)
  warm_start: 0           # -, the committed sweep's setups nearest the paper, evaluated first (0: none; space sweep only)
  cmaes_sigma: 0.1        # -, CMA-ES's initial step in the factors' unit cube, around the best warm start
  fixed: {}               # factor: value held, not searched (e.g. control_period: 0.001)
  near_distance: 0.5      # -, the claims near the paper: every evaluated setup within this distance (a typical cell within ×1.65)
  around: 32              # -, setups sampled around the best (Sobol in a box), for the claims there
  around_radius: 0.05     # -, the box's half-width in the unit cube of every searched factor
  # -, sweep: the sweep's factors (28 dimensions), or infer: each replaced by its infer.priors entry
  # (method §13's mechanisms: each controller's α, Ts to 20 ms, the run's length, delay, lag; 34
  # dimensions). The sweep's space cannot hold the paper's error shape (method §8); the inference's
  # reached 0.151 in 332 setups where the sweep's reached 0.444 (docs/method.md)
  space: infer

infer:
  # `stsmc infer` (method §13): which setups give the paper's Tables 1–2? ABC-SMC (pyabc) over the
  # scenario space: the prior is every factor sweep.factors varies (each replaced by its entry in
  # `priors`) and the initial error's direction per joint; the discrepancy is method §10's distance
  # of a setup's six paired runs. Generation 0 keeps the prior's setups whose six runs finish; each
  # next ε is a weighted quantile of the last generation's distances.
  seed: 2013              # -, seeds each generation's proposals (with its index) and the baselines' design draws
  population: 128         # -, setups accepted per generation (particles): n_eff 55–102 in generations 6–8 (the
                          # weights degenerate as ε tightens; 256 particles in a generation 9 gave n_eff 6)
  max_generations: 9      # -, generations at most (0: the prior): the committed inference's 0–4, then 5–8 resumed
                          # with early rejection (each next ε the weighted median of the last generation's distances)
  budget_runs: 360000     # runs, at most this many for the search counted as 6 per setup evaluated (early rejection
                          # runs fewer: the runs saved are in inference.json); 60 000 setups, far above the 28 000
                          # that generations 0–8 took
  minimum_epsilon: 0.35   # -, stop once a generation's ε is at or below this (a typical cell within ≈ 42 %)
  epsilon_drop: 0.05      # -, ε stops falling: stop when the next ε would be less than 5 % below the last
  epsilon_quantile: 0.5   # -, the next ε: the weighted median of the last generation's distances
  duration: 5.0           # s, simulated time of every run when the priors leave the duration out (they hold it below)
  fixed: {}               # factor: value held, not inferred
  priors:                 # the scenario space widened where the paper's error shape lies (method §8, §13)
    # the mechanisms of the paper's error shape (method §8, §13): slow sliding surfaces, each of the paper's
    # three its own slope (a shared α is an assumption to test: the three marginals say whether they must
    # differ; the shared α stays for the baselines'), a fixed-step model's sample periods, the run's length
    # and a real drive's delays on the applied torque, in both conditions
    sliding_slope: {distribution: log_uniform, low: 0.1, high: 50.0}                           # 1/s, α (the baselines')
    tsmc_sliding_slope: {distribution: log_uniform, low: 0.1, high: 50.0}                      # 1/s, TSMC's α
    esmc_sliding_slope: {distribution: log_uniform, low: 0.1, high: 50.0}                      # 1/s, ESMC's α
    hostsmc_sliding_slope: {distribution: log_uniform, low: 0.1, high: 50.0}                   # 1/s, HOSTSMC's α
    control_period: {distribution: choice, values: [0.0005, 0.001, 0.002, 0.005, 0.01, 0.02]}  # s, Ts
    duration: {distribution: log_uniform, low: 2.0, high: 20.0}                                # s, the run's length
    computation_delay: {distribution: choice, values: [0, 1, 2]}                               # samples, on τ
    actuator_lag: {distribution: uniform, low: 0.0, high: 0.02}                                # s, first-order (< 1e-4: none)
  # resample-move (method §13): the final population resampled by weight and each copy moved by ABC-MCMC at its
  # ε (a random walk in the probit coordinates, accepted by the prior's ratio, then only within ε) — the weights
  # of generations 6–8 degenerated (n_eff 102, 76, 55 of 128); the moved copies are equally weighted
  move_sweeps: 100        # -, sweeps of the 128 copies at most
  move_share: 0.99        # -, stop once 99 % of the copies moved at least once (Drovandi & Pettitt 2011)
  move_step: 0.3          # -, the step × the population's covariance factor: at 2.38/√34 = 0.41 (a Gaussian
                          # target's optimum) 4.7 % of the copies moved per sweep (≈ 96 sweeps for 99 %); a
                          # shorter step passes the prior's ratio and ε more often for fewer simulations in all
  versus: [computed_torque, boundary_layer]   # run on the posterior's setups (4 runs each, outside the budget)

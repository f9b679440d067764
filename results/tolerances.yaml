# Per-metric tolerances of `stsmc check` (pipeline/check.py): a value passes if
# |fresh − baseline| ≤ atol + rtol·|baseline|. Lookup: "controller/condition/metric", exact
# metric name, then the globs below in order, then `default`.
#
# Why these numbers: with the pinned versions of constraints.txt the pipeline is deterministic
# and reproduces the baseline bit for bit on the same kind of machine. The tolerances only
# absorb last-bit differences of libm/BLAS on another CPU, which can flip a sgn(S) decision
# somewhere and so move chattering measures by ~1 % while the tracking errors barely move.
# Any change to a controller, the model, the reference or a metric moves these by far more;
# a 50 % worse RMS error fails by a factor of ~500.
default: {rtol: 1.0e-3, atol: 1.0e-12}
metrics:
  "*_error_m*": {rtol: 1.0e-3, atol: 1.0e-9}          # m: Table 1/2 and e_p statistics
  "rms_joint_error_rad*": {rtol: 1.0e-3, atol: 1.0e-9}  # rad
  "torque_total_variation*": {rtol: 2.0e-2}            # N·m/s: chattering, switching-sensitive
  "torque_hf_power_share*": {atol: 5.0e-3}             # share in [0, 1]
  "rms_torque*": {rtol: 5.0e-3}                        # N·m
  "reaching_time_s*": {atol: 5.0e-3}                   # s: five control periods
  "observer_velocity_rms_error*": {rtol: 2.0e-2}       # rad/s
  "lambda_estimation_rms_error*": {rtol: 2.0e-2}       # rad/s²
  "reached_sliding_band*": {atol: 0.0}                 # 0/1 flag: must not change
  "duration_s": {atol: 1.0e-12}                        # s
  "error_mean_square_share_before_steady": {atol: 1.0e-3}  # share in [0, 1]
  "lambda_over_gamma_max*": {rtol: 2.0e-2}             # max of single samples: switching-sensitive
  "lambda_error_over_delta_max*": {rtol: 2.0e-2}       # idem
# A sweep's claims.json (`stsmc check --sweep-baseline`, flattened by pipeline/check.py's
# claims_as_metrics into "claims/<claim>/k", "ratios/<ratio>/median", "nearest/rank1/distance").
# Counts must not move: a claim that flips in one scenario is a changed result. Shares and
# intervals are functions of k and n (last-bit only). Ratios and distances are of errors, whose
# cross-CPU tolerance is 1e-3 above: a ratio of two such errors moves by up to 2e-3.
  "claims/*/k": {atol: 0.0}
  "claims/*/n": {atol: 0.0}
  "claims/*/not_usable_*": {atol: 0.0}
  "claims/*": {atol: 1.0e-12}
  "ratios/*/n": {atol: 0.0}
  "ratios/*": {rtol: 2.0e-3}
  "nearest/*/scenario": {atol: 0.0}
  "nearest/summary/*": {atol: 0.0}
  "nearest/*": {rtol: 2.0e-3}
# Metrics of a single sample or of the chattering once S ≈ 0, which another CPU's last bits can
# move by far more than the tolerances above: a sgn(S) decision flipped in the steady state moves
# the final error, a reaching time at the end of a run and the errors after T₀ of a chattering
# run (seen between two machines: final_error_m ×0.4–2.5, average_error_steady_m 0.8 %, a joint's
# reaching time 6.5 → 10 s, in certain runs whose whole-run errors agreed to 1e-7). `stsmc verify`
# judges them only in a run whose other metrics are bit-identical to the committed ones (the same
# trajectory: any difference is then the code's); in a run that differs in the last bits (another
# CPU) they are reported, not judged, and its whole-run metrics are held to the tolerances above.
switching_sensitive:
  - "final_error_m*"
  - "reaching_time_s*"
  - "reached_sliding_band*"
  - "*_steady*"

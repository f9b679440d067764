"""The compiled twin (`pipeline/sim/twin.py`) against the Drake closed loop it replicates (method §12).

Equivalence is measured, not assumed: for every default run (the paper's three and the two
baselines × certain/uncertain, params.yaml, the full 10 s) and for a run with measurement noise,
encoder rounding, a torque limit and Ts = 2 ms, the twin's log must give every whole-run metric
of `metrics.run_metrics` within results/tolerances.yaml of Drake's, and its q(t) must agree to
1e-9 rad up to the first sample where the sign of any sliding variable differs.

Why 1e-9 rad: both integrate the same equations with the same RK3 steps in the same order; the
only difference is the round-off of the forward dynamics (Drake's articulated-body algorithm,
the twin's composite-rigid-body M and Cholesky solve, ≈ 1e-16 relative per evaluation). Measured
over the 10 s default runs: |Δq| ≤ 1e-13 rad for TSMC and the baselines, 7e-11 (ESMC) and 2e-10
(HOSTSMC) uncertain, where the observer feeds the round-off back; 1e-9 leaves a margin of 5 over
the largest and is six orders below the runs' tracking errors (≈ 1e-3 rad). On this machine no
default run has a sign flip of S within its 10 s, so q agrees over the whole run. After a sign flip of S the switching laws take
different branches and the trajectories agree only statistically: that is what the metric
tolerances (made for last-bit differences between CPUs, results/tolerances.yaml) judge.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stsmc.models.forward_dynamics import ForwardDynamicsWork, forward_dynamics_into
from stsmc.models.rigid_body import dynamics_terms
from stsmc.pipeline.analysis.metrics import run_metrics
from stsmc.pipeline.analysis.regression import load_tolerances, tolerance_for
from stsmc.pipeline.config import with_values
from stsmc.pipeline.control.design import resolve_gains
from stsmc.pipeline.interfaces import BUILTIN_CONTROLLER_NAMES, CONDITION_NAMES
from stsmc.pipeline.sim.drake import simulate_run
from stsmc.pipeline.sim.run import compiled_model, plant_variation
from stsmc.pipeline.sim.twin import TwinUnsupported, simulate_run_twin
from stsmc.pipeline.sim.twin_kernels import next_sample_time

REPO = Path(__file__).resolve().parents[1]
TOLERANCES = load_tolerances(REPO / "results" / "tolerances.yaml")
# Before the first sign flip of S the two differ by round-off only (module docstring) [rad].
TRAJECTORY_ATOL = 1e-9


def both_engines(params, gains, controller: str, condition: str):
    """The Drake run and the twin's, both with the true λ (the λ metrics need it) and the
    gains in the metadata (the bound diagnostics need them)."""
    common = dict(params=params, controller_name=controller, condition_name=condition,
                  gains=gains, metadata={"gains": gains}, true_uncertainty=True)
    return simulate_run(**common), simulate_run_twin(**common)


def first_sign_difference(drake, twin) -> int:
    """The first sample where sgn S of some joint differs (the log's length if none)."""
    differs = np.any(np.sign(drake.log.sliding) != np.sign(twin.log.sliding), axis=1)
    return int(np.argmax(differs)) if differs.any() else len(differs)


def metric_deviations(params, drake, twin, controller: str, condition: str) -> list[str]:
    """Every metric of the twin's log outside its tolerance of Drake's, and the largest
    |difference| / allowed over all metrics (printed by the tests on failure)."""
    report = params.report
    options = dict(chattering_cutoff_hz=report.chattering_cutoff_hz,
                   reaching_band=report.reaching_band,
                   steady_state_from_s=report.steady_state_from_s)
    reference, candidate = run_metrics(drake.log, **options), run_metrics(twin.log, **options)
    assert set(reference) == set(candidate)
    outside, worst = [], (0.0, "")
    for name, value in reference.items():
        other = candidate[name]
        if not (np.isfinite(value) and np.isfinite(other)):
            if not (value == other or (np.isnan(value) and np.isnan(other))):
                outside.append(f"{name}: drake {value}, twin {other}")
            continue
        tolerance = tolerance_for(TOLERANCES, controller, condition, name)
        allowed = tolerance["atol"] + tolerance["rtol"] * abs(value)
        difference = abs(other - value)
        share = difference / allowed if allowed > 0 else (0.0 if difference == 0 else np.inf)
        worst = max(worst, (share, name))
        if difference > allowed:
            outside.append(f"{name}: drake {value!r}, twin {other!r}, |Δ| {difference:.3g} > "
                           f"allowed {allowed:.3g}")
    return outside, worst


def assert_twin_matches(params, drake, twin, controller: str, condition: str) -> None:
    assert twin.status == drake.status == "ok", (drake.message, twin.message)
    assert twin.log.metadata == drake.log.metadata
    np.testing.assert_array_equal(twin.log.t, drake.log.t)
    np.testing.assert_array_equal(twin.log.q_d, drake.log.q_d)
    first = first_sign_difference(drake, twin)
    flip = f"first sign difference of S at t = {drake.log.t[min(first, len(drake.log.t) - 1)]:.3f} s"
    if first == len(drake.log.t):
        flip = "no sign difference of S"
    gap = np.abs(twin.log.q[:first] - drake.log.q[:first]).max()
    assert gap <= TRAJECTORY_ATOL, f"|Δq| = {gap:.3g} rad before the {flip}"
    outside, (share, name) = metric_deviations(params, drake, twin, controller, condition)
    assert not outside, (f"{controller}/{condition} ({flip}; largest |Δ|/allowed {share:.3g} "
                         f"on {name}):\n" + "\n".join(outside))


@pytest.mark.slow
@pytest.mark.parametrize("condition", CONDITION_NAMES)
@pytest.mark.parametrize("controller", BUILTIN_CONTROLLER_NAMES)
def test_the_twin_reproduces_each_default_run(params, gains, controller, condition) -> None:
    """The paper's three and the two baselines (all compiled steps), full 10 s of params.yaml."""
    drake, twin = both_engines(params, gains, controller, condition)
    assert_twin_matches(params, drake, twin, controller, condition)


def test_the_twin_reproduces_noise_encoder_torque_limit_and_a_slower_control_period(params) -> None:
    """What the controllers measure and apply, beyond the paper: Gaussian noise and encoder
    rounding on the measured q (the same pre-drawn noise rows), a torque limit that clips in the
    reaching phase (60 N·m, below the runs' peak torque: asserted), and Ts = 2 ms with
    max_step 1 ms (two integration steps per control period). 3 s: the reaching phase, where
    the limit bites, and two seconds of sliding."""
    changed = with_values(params, {
        "simulation.duration": 3.0,
        "simulation.control_period": 0.002,
        "simulation.measurement.noise_std": 1e-5,
        "simulation.measurement.quantization": "encoder",
        "controllers.torque_limit": [60.0] * 6,
    }, "test")
    gains = resolve_gains(changed)
    for controller in ("tsmc", "hostsmc"):
        drake, twin = both_engines(changed, gains, controller, "uncertain")
        assert np.abs(drake.log.tau).max() == pytest.approx(60.0)  # the limit did clip
        assert_twin_matches(changed, drake, twin, controller, "uncertain")


def test_the_twin_takes_drakes_steps_when_max_step_does_not_divide_the_control_period(params) -> None:
    """max_step = 0.7 ms, Ts = 1 ms: Drake steps 0.7 ms, then stretches the next step to end on
    the control instant (0.3 ms, within 1.01·max_step of it); an off-by-one step here would show
    as a trajectory gap far above round-off (≈ 1e-7 rad over 1 s)."""
    changed = with_values(params, {"simulation.duration": 1.0, "simulation.max_step": 0.0007},
                          "test")
    gains = resolve_gains(changed)
    drake, twin = both_engines(changed, gains, "esmc", "uncertain")
    assert_twin_matches(changed, drake, twin, "esmc", "uncertain")


def test_a_diverging_run_stops_at_the_same_step_with_the_same_message(params, gains) -> None:
    short = with_values(params, {"simulation.duration": 0.5}, "test")
    bad = {**gains, "tsmc": {"switching_gain": [1e7] * 6}}
    common = dict(params=short, controller_name="tsmc", condition_name="certain", gains=bad)
    drake, twin = simulate_run(**common), simulate_run_twin(**common)
    assert twin.status == drake.status == "diverged"
    assert twin.message == drake.message
    assert len(twin.log.t) == len(drake.log.t) < 10
    np.testing.assert_array_equal(twin.log.tau, drake.log.tau)
    np.testing.assert_array_equal(twin.log.p_d, drake.log.p_d)  # p_d of the steps it took


def test_the_reference_is_computed_once_per_setup_and_logged_as_drake_logs_it(
        params, gains, monkeypatch) -> None:
    """The twin keeps q_d and p_d along a setup's run per process (`reference_along_run`):
    bit for bit what the Drake run logs, and a log's own arrays, which a caller may change."""
    from stsmc.pipeline.sim import twin

    along = []  # the reference evaluated along a run (not at t = 0 for q(0))

    class CountingReference(twin.Reference):
        def __call__(self, t):
            if np.ndim(t) > 0:
                along.append(len(t))
            return super().__call__(t)

    monkeypatch.setattr(twin, "Reference", CountingReference)
    twin._reference_cache.clear()
    short = with_values(params, {"simulation.duration": 0.3}, "test")
    common = dict(params=short, condition_name="uncertain", gains=gains)
    drake = simulate_run(controller_name="tsmc", **common)
    first = simulate_run_twin(controller_name="tsmc", **common)
    again = simulate_run_twin(controller_name="hostsmc", **common)  # from the cache
    assert along == [300] and len(twin._reference_cache) == 1  # computed once, 0.3 s at 1 ms
    for outcome in (first, again):
        np.testing.assert_array_equal(outcome.log.q_d, drake.log.q_d)
        np.testing.assert_array_equal(outcome.log.p_d, drake.log.p_d)
    again.log.p_d[:] = 0.0
    again.log.q_d[:] = 0.0
    third = simulate_run_twin(controller_name="tsmc", **common)
    np.testing.assert_array_equal(third.log.p_d, drake.log.p_d)
    np.testing.assert_array_equal(third.log.q, first.log.q)


def test_the_twin_refuses_what_only_drake_runs(params, gains) -> None:
    with pytest.raises(TwinUnsupported, match="not_a_builtin"):
        simulate_run_twin(params=params, controller_name="not_a_builtin",
                          condition_name="certain", gains=gains)
    variable = with_values(params, {"simulation.error_control": True}, "test")
    with pytest.raises(TwinUnsupported, match="runge_kutta3"):
        simulate_run_twin(params=variable, controller_name="tsmc", condition_name="certain",
                          gains=gains)
    assert issubclass(TwinUnsupported, ValueError)  # a ParamsError: callers fall back to Drake


def test_lambda_is_unknown_unless_asked(params, gains) -> None:
    short = with_values(params, {"simulation.duration": 0.2}, "test")
    outcome = simulate_run_twin(params=short, controller_name="esmc", condition_name="uncertain",
                                gains=gains)
    assert np.isnan(outcome.log.lambda_true).all()
    certain = simulate_run_twin(params=short, controller_name="esmc", condition_name="certain",
                                gains=gains)
    assert not certain.log.lambda_true.any()


@pytest.mark.parametrize("condition", CONDITION_NAMES)
def test_forward_dynamics_solves_the_inverse_dynamics(params, condition) -> None:
    """CRBA + Cholesky against `dynamics_terms` (six inverse-dynamics passes) and a numpy solve,
    on random states of the true plant: round-off only (≤ 1e-13 relative)."""
    model = compiled_model(plant_variation(params.conditions.get(condition)))
    work = ForwardDynamicsWork(model.tree).arrays()
    rng = np.random.default_rng(25)
    acceleration = np.empty(6)
    for _ in range(100):
        q, v, force = rng.uniform(-3, 3, 6), rng.normal(0, 2, 6), rng.normal(0, 50, 6)
        forward_dynamics_into(*model.tree_arrays, q, v, force, *work, acceleration)
        mass_matrix, coriolis, gravity = dynamics_terms(*model.tree_arrays, q, v)
        expected = np.linalg.solve(mass_matrix, force - coriolis - gravity)
        np.testing.assert_allclose(acceleration, expected, rtol=0, atol=1e-13 * np.abs(expected).max())


def test_control_instants_are_drakes() -> None:
    """`GetNextSampleTime`: the next k·Ts strictly after t, also from an instant itself."""
    assert next_sample_time(0.0, 0.001) == 0.001
    assert next_sample_time(0.0007, 0.001) == 0.001
    assert next_sample_time(3 * 0.001, 0.001) == 4 * 0.001


# --- the mechanisms of method §13: the drive, the control period, each controller's α, the run's
# length. Short runs (1 s; the duration factor's 2 s): a mechanism acts from the first sample,
# and no case here has a sign difference of S within it on this machine (measured), so q is
# compared over the whole run; the test asks for at least the first half, or the comparison of
# q would prove little. Drake ≈ 0.2 s and the twin ≈ 0.04 s per case here.

OWN_SLOPES = {"controllers.tsmc.sliding_slope": [3.0] * 6,  # shared α stays 10 1/s
              "controllers.esmc.sliding_slope": [0.1] * 6,  # the widened space's slowest
              "controllers.hostsmc.sliding_slope": [30.0] * 6}
MECHANISM_CASES = {
    "delay of 1 sample": ({"simulation.computation_delay": 1}, "hostsmc", "uncertain"),
    "delay of 2 samples": ({"simulation.computation_delay": 2}, "esmc", "certain"),
    "lag of 5 ms": ({"simulation.actuator_lag": 0.005}, "hostsmc", "uncertain"),
    "lag of 20 ms": ({"simulation.actuator_lag": 0.02}, "tsmc", "certain"),
    "Ts = 10 ms": ({"simulation.control_period": 0.01}, "esmc", "uncertain"),
    # a Simulink-like fixed step with everything at its widest: 20 integration steps a sample,
    # the delay's buffer and the lag's states over them
    "Ts = 20 ms, delay 2, lag 20 ms, α = 2": ({
        "simulation.control_period": 0.02, "simulation.computation_delay": 2,
        "simulation.actuator_lag": 0.02, "controllers.sliding_slope": [2.0] * 6},
        "hostsmc", "uncertain"),
    "own α: TSMC": (OWN_SLOPES, "tsmc", "certain"),
    "own α: ESMC": (OWN_SLOPES, "esmc", "uncertain"),
    "own α: HOSTSMC": (OWN_SLOPES, "hostsmc", "uncertain"),
}


def assert_actuation_matches(drake, twin) -> None:
    """The felt torque each engine reads at t_k agrees as the computed torques do: it is those
    torques delayed, and the lag's RK3 step (amplification R ∈ (0, 1) for h/T ≤ 1.25) makes its
    state a convex combination of them and the hold torque, so the engines' difference in it is
    at most their largest difference in τ, plus the lag step's own round-off (≤ 1e-15 of the
    peak torque: a few ulps per step; 1e-12 of it leaves a margin of 1000)."""
    if drake.actuation is None:
        assert twin.actuation is None
        return
    first = first_sign_difference(drake, twin)
    assert drake.actuation.shape == twin.actuation.shape
    assert np.isfinite(drake.actuation).all() and np.isfinite(twin.actuation).all()
    tau_gap = np.abs(twin.log.tau[:first] - drake.log.tau[:first]).max()
    gap = np.abs(twin.actuation[:first] - drake.actuation[:first]).max()
    assert gap <= tau_gap + 1e-12 * np.abs(drake.log.tau).max(), (gap, tau_gap)


@pytest.mark.parametrize("case", list(MECHANISM_CASES))
def test_the_twin_reproduces_the_mechanisms(params, case) -> None:
    overrides, controller, condition = MECHANISM_CASES[case]
    changed = with_values(params, {"simulation.duration": 1.0, **overrides}, "test")
    gains = resolve_gains(changed)
    drake, twin = both_engines(changed, gains, controller, condition)
    assert first_sign_difference(drake, twin) > len(drake.log.t) // 2  # see above
    assert_twin_matches(changed, drake, twin, controller, condition)
    assert_actuation_matches(drake, twin)


def test_the_twin_reproduces_a_2_s_scenario_of_the_duration_factor(params) -> None:
    """`sweep.factors.duration` sets a scenario's run length: 2 s (the widened space's shortest),
    the bounds' horizon kept at 10 s (a shorter run keeps the gains of the longer one), and its
    steady-state window t ≥ 1 s filled (the steady-state metrics exist)."""
    from stsmc.pipeline.config import params_from_dict
    from stsmc.pipeline.studies.scenarios import scenario

    data = params.to_dict()
    data["sweep"]["factors"]["duration"] = 2.0
    setup = scenario(params_from_dict(data, source="test"), 0).params
    assert setup.simulation.duration == 2.0
    assert setup.controllers.bounds.horizon == params.controllers.bounds.horizon
    gains = resolve_gains(setup)
    drake, twin = both_engines(setup, gains, "hostsmc", "uncertain")
    assert len(drake.log.t) == round(2.0 / setup.simulation.control_period)
    assert_twin_matches(setup, drake, twin, "hostsmc", "uncertain")
    report = params.report
    metrics = run_metrics(drake.log, chattering_cutoff_hz=report.chattering_cutoff_hz,
                          reaching_band=report.reaching_band,
                          steady_state_from_s=report.steady_state_from_s)
    assert np.isfinite(metrics["rms_error_steady_m"])


def test_a_twin_prime_run_is_the_twin_under_a_reproducible_one_ulp_perturbation(params) -> None:
    """The chaos floor's twin′ (`perturbation`): ε = 0 is the twin bit for bit (the kernel
    skips the perturbation); ε = 2⁻⁵² moves q off the twin's by round-off only over 0.5 s of
    HOSTSMC uncertain (|Δq| ≤ 1e-9 rad, the check's TRAJECTORY_ATOL, yet not bit-identical: it
    did perturb), the same bits again for the same seed and other bits for another seed."""
    changed = with_values(params, {"simulation.duration": 0.5}, "test")
    gains = resolve_gains(changed)
    run = dict(params=changed, controller_name="hostsmc", condition_name="uncertain",
               gains=gains, metadata={"gains": gains})
    twin = simulate_run_twin(**run)
    zero = simulate_run_twin(**run, perturbation=0.0, perturbation_seed=7)
    assert np.array_equal(twin.log.q, zero.log.q) and np.array_equal(twin.log.tau, zero.log.tau)
    first = simulate_run_twin(**run, perturbation=2.0 ** -52, perturbation_seed=1)
    again = simulate_run_twin(**run, perturbation=2.0 ** -52, perturbation_seed=1)
    other = simulate_run_twin(**run, perturbation=2.0 ** -52, perturbation_seed=2)
    assert np.array_equal(first.log.q, again.log.q)
    gap = np.abs(first.log.q - twin.log.q).max()
    assert 0.0 < gap <= TRAJECTORY_ATOL
    assert not np.array_equal(first.log.q, other.log.q)

"""The mechanisms of method §13 as parameters and factors: a computation delay, an actuator lag, each
controller's own α, the run's duration, and the widened α and Ts.

- Neutral values change nothing: every committed parameter file keeps its `Params.hash()` and
  the studies' identity hashes recorded in results/ (computed before these keys existed), a
  neutral value written out loads to the same parameters, and no Drake system is added.
- Hand-built known answers, read from Drake runs: the felt torque of a d-sample delay is the
  computed one shifted by d samples; a lag's state under a torque step is RK3's own discrete
  solution, within RK3's error of 1 − exp(−t/T); each controller's S uses its own α.
- Scenarios and the studies' search spaces take the optional factors; bad input is one line
  (and exit 2 from the command line).
The twin's agreement with Drake on the mechanisms is in tests/test_twin.py.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from stsmc.pipeline.config import ParamsError, load_params, params_from_dict, with_values
from stsmc.pipeline.control.design import resolve_gains
from stsmc.pipeline.sim.drake import simulate_run

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "params.yaml"
RESULTS = REPO / "results"


@pytest.fixture(scope="module")
def params():
    return load_params(PARAMS)


@pytest.fixture(scope="module")
def raw() -> dict:
    return yaml.safe_load(PARAMS.read_text(encoding="utf-8"))


def edited(raw: dict, edits: dict) -> dict:
    data = copy.deepcopy(raw)
    for dotted, value in edits.items():
        *parents, last = dotted.split(".")
        node = data
        for key in parents:
            node = node[key]
        node[last] = value
    return data


def parquet_metadata(path: Path, key: bytes) -> dict:
    import pyarrow.parquet as pq

    return json.loads(pq.read_schema(path).metadata[key])


# --------------------------------------------------------------------------------- neutral values


def test_the_committed_files_keep_the_hashes_their_results_were_made_with(params) -> None:
    """The hashes recorded in results/ when they were computed, before these keys existed: a
    changed canonical dict would mark every committed result "computed with other parameters"."""
    import pandas as pd

    from stsmc.pipeline.studies.calibrate.run import calibrate_hash, study_params
    from stsmc.pipeline.studies.scenarios import scenario
    from stsmc.pipeline.studies.sweep.run import sweep_hash, with_overrides
    from stsmc.pipeline.studies.tune.run import setup_names, tune_hash

    metrics = json.loads((RESULTS / "metrics.json").read_text())
    assert params.hash() == metrics["provenance"]["params_hash"]
    short = json.loads((RESULTS / "baselines" / "short-2s" / "metrics.json").read_text())
    assert with_values(params, {"simulation.duration": 2.0}, "test").hash() == \
        short["provenance"]["params_hash"]

    runs = pd.read_parquet(RESULTS / "sweep" / "runs.parquet",
                           columns=["scenario", "params_hash", "sweep_hash", "max_step_s"])
    assert set(runs["sweep_hash"]) == {sweep_hash(params)}
    assert parquet_metadata(RESULTS / "sweep" / "runs.parquet", b"stsmc.sweep")["sweep_hash"] == \
        sweep_hash(params)
    # each scenario's own parameters, every section a run reads — of scenarios whose max_step
    # is the file's: one the friction's stiffness shortens comes from eigenvalues whose last bits
    # depend on the CPU (scenarios.friction_stiffness), and so does that scenario's hash
    plain = sorted(set(runs[runs["max_step_s"] == params.simulation.max_step]["scenario"]))[:3]
    assert len(plain) == 3
    for index in plain:
        (recorded,) = set(runs[runs["scenario"] == index]["params_hash"])
        assert scenario(params, index).params.hash() == recorded
    tiny = json.loads((RESULTS / "baselines" / "sweep-tiny" / "claims.json").read_text())
    size = tiny["provenance"]
    assert sweep_hash(with_overrides(params, scenarios=size["scenarios"],
                                     duration=size["duration_s"])) == size["sweep_hash"]

    # the tune section as the committed study recorded it (the file's may have moved on since)
    tune = parquet_metadata(RESULTS / "tune" / "trials.parquet", b"stsmc.tune")
    made_with = with_values(params, {
        "tune.seed": tune["seed"], "tune.trials": tune["trials"], "tune.batch": tune["batch"],
        "tune.duration": tune["duration_s"], "tune.default_setup": "default" in tune["setups"],
        "tune.scenarios": [int(s) for s in tune["setups"] if s != "default"]}, "the committed tune's")
    assert tune_hash(made_with, setup_names(made_with)) == tune["tune_hash"]
    calibration = parquet_metadata(RESULTS / "calibration" / "trials.parquet", b"stsmc.calibrate")
    assert calibrate_hash(study_params(params), []) == calibration["params_identity"]

    best = load_params(RESULTS / "calibration" / "best.yaml")
    rows = pd.read_parquet(RESULTS / "calibration" / "runs.parquet",
                           columns=["scenario", "params_hash"])
    trial = int(next(line for line in (RESULTS / "calibration" / "best.yaml").read_text().splitlines()
                     if "(trial " in line).split("(trial ")[1].split(",")[0])
    assert set(rows[rows["scenario"] == trial]["params_hash"]) == {best.hash()}
    # and best.yaml is still exactly what its parameters write
    body = "".join(line for line in (RESULTS / "calibration" / "best.yaml").read_text()
                   .splitlines(keepends=True) if not line.startswith("#"))
    assert yaml.safe_dump(best.to_dict(), sort_keys=False, allow_unicode=True) == body


NEUTRAL = {"simulation.computation_delay": 0, "simulation.actuator_lag": 0.0,
           "controllers.tsmc.sliding_slope": None, "controllers.esmc.sliding_slope": None,
           "controllers.hostsmc.sliding_slope": None}


def test_neutral_values_written_out_are_the_same_parameters(params, raw) -> None:
    written = params_from_dict(edited(raw, NEUTRAL), source="neutral.yaml")
    assert written == params
    assert written.to_dict() == params.to_dict()
    assert written.hash() == params.hash()
    for dotted in NEUTRAL:  # left out of the canonical dict, as before the keys existed
        section, key = dotted.rsplit(".", 1)
        node = params.to_dict()
        for part in section.split("."):
            node = node[part]
        assert key not in node
    # an absent optional factor is no factor; a file's `null` for `duration` is the same
    assert "duration" not in params.sweep.factors.names()
    no_duration = params_from_dict(edited(raw, {"sweep.factors.duration": None}), source="x")
    assert no_duration == params


@pytest.mark.parametrize(("dotted", "value"), [
    ("simulation.computation_delay", 1),
    ("simulation.actuator_lag", 0.005),
    ("controllers.esmc.sliding_slope", [2.0] * 6),
])
def test_a_mechanism_in_use_is_in_the_dict_and_the_hash(params, raw, dotted, value) -> None:
    changed = params_from_dict(edited(raw, {dotted: value}), source="x")
    assert changed.hash() != params.hash()
    assert params_from_dict(changed.to_dict(), source="again") == changed  # round trip


def test_at_neutral_no_drive_is_built(params) -> None:
    """No delay, no lag: the adapter's torque goes straight to the plant (the diagram of every
    committed run), and nothing is recorded or computed beyond what was."""
    from pydrake.systems.framework import DiagramBuilder

    from stsmc.pipeline.sim.drake import build_closed_loop
    from stsmc.pipeline.sim.run import Actuator, JointForces, compiled_model, plant_variation

    condition = params.conditions.uncertain
    actuator = Actuator.of(params.simulation, np.zeros(6), compiled_model())
    assert not actuator.present
    builder = DiagramBuilder()
    from pydrake.systems.primitives import ConstantVectorSource

    _, drive = build_closed_loop(builder, variation=plant_variation(condition),
                                 forces=JointForces(condition),
                                 torque_source=ConstantVectorSource(np.zeros(6)), actuator=actuator)
    assert drive is None
    names = sorted(type(s).__name__ for s in builder.GetSystems())
    assert names == ["ConstantVectorSource", "MultibodyPlant", "Sine"]
    short = with_values(params, {"simulation.duration": 0.05}, "test")
    outcome = simulate_run(params=short, controller_name="tsmc", condition_name="certain",
                           gains=resolve_gains(short))
    assert outcome.actuation is None
    assert not outcome.log.lambda_true.any()  # certain, fed τ itself: λ ≡ 0 without computing


# --------------------------------------------------------------------------------- known answers


@pytest.mark.parametrize("delay", [1, 2])
def test_a_delay_applies_the_computed_torque_d_samples_later(params, delay) -> None:
    """Read from Drake's plant input at each t_k (before the instant's updates, i.e. what acted
    over [t_{k−1}, t_k)): the hold torque g₀(q(0)) for k ≤ d, then τ_{k−1−d} exactly — a delay
    copies values, so equality is to the bit."""
    from stsmc.pipeline.control.reference import Reference
    from stsmc.pipeline.sim.run import compiled_model

    changed = with_values(params, {"simulation.duration": 0.2,
                                   "simulation.computation_delay": delay}, "test")
    outcome = simulate_run(params=changed, controller_name="hostsmc", condition_name="uncertain",
                           gains=resolve_gains(changed))
    assert outcome.status == "ok"
    felt, tau = outcome.actuation, outcome.log.tau
    q0 = Reference(changed.reference).initial_position()
    hold = compiled_model().inverse_dynamics(q0, np.zeros(6), np.zeros(6))
    np.testing.assert_array_equal(felt[: delay + 1], np.tile(hold, (delay + 1, 1)))
    np.testing.assert_array_equal(felt[delay + 1:], tau[: len(tau) - delay - 1])
    assert not np.array_equal(tau[1:], tau[:-1])  # the torque does change: the shift is seen


@pytest.mark.parametrize("lag", [0.005, 0.02])
def test_a_lag_follows_a_torque_step_as_rk3_integrates_it(params, lag) -> None:
    """A constant torque u through the lag from its hold value h, in the run's own diagram
    (`build_closed_loop`, fixed-step RK3 at max_step = 1 ms): Drake's filter state after n steps
    is RK3's discrete solution u + (h − u)·R(z)ⁿ, z = −max_step/T, R(z) = 1 + z + z²/2 + z³/6,
    to round-off (1e-12 of |h − u|: ≈ 100 steps of a few ulps); and that is within RK3's error of
    the exact u + (h − u)·exp(−t/T): n·|R(z) − eᶻ|·max(R, eᶻ)ⁿ⁻¹ (the local errors, carried),
    ≈ 1.4e-4 of the step for T = 5 ms (largest at t ≈ T) and 2e-6 for 20 ms."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from stsmc.pipeline.sim.drake import build_closed_loop, make_simulator
    from stsmc.pipeline.sim.run import Actuator, JointForces, plant_variation

    sim = params.simulation
    hold = np.array([20.0, -40.0, 10.0, 1.0, -0.5, 0.2])
    step = np.array([30.0, -20.0, -10.0, 2.0, 0.5, -0.2])  # u − h [N·m]
    condition = params.conditions.certain
    builder = DiagramBuilder()
    plant, drive = build_closed_loop(
        builder, variation=plant_variation(condition), forces=JointForces(condition),
        torque_source=ConstantVectorSource(hold + step),
        actuator=Actuator(sim.control_period, 0, lag, hold))
    simulator = make_simulator(builder.Build(), sim)
    context = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), [0.0, 0.78, -1.57, 0.0, 0.78, 0.0])
    drive.initialize(context)
    lag_context = drive.lag.GetMyContextFromRoot(context)
    simulator.Initialize()
    z = -sim.max_step / lag
    amplification = 1 + z + z**2 / 2 + z**3 / 6
    for n in (1, 5, 20, 60, 100):
        simulator.AdvanceTo(n * sim.max_step)
        state = lag_context.get_continuous_state_vector().CopyToVector()
        rk3 = hold + step * (1 - amplification**n)
        np.testing.assert_allclose(state, rk3, rtol=0, atol=1e-12 * np.abs(step).max())
        exact = hold + step * (1 - math.exp(-n * sim.max_step / lag))
        carried = n * abs(amplification - math.exp(z)) * max(amplification, math.exp(z)) ** (n - 1)
        assert np.all(np.abs(state - exact) <= carried * np.abs(step) + 1e-12 * np.abs(step).max())
        assert np.all(np.abs(state - exact) <= 1.5e-4 * np.abs(step))


def test_each_controller_s_surface_uses_its_own_slope(params) -> None:
    """S = α e + (x̂₂ − q̇_d) with the controller's own α (the shared one, 10 1/s, elsewhere):
    from the logged q, q_d, x̂₂ and q̇_d of a Drake run (exact measurement), to round-off of the
    products (1e-12 rad/s on |S| ≲ 10)."""
    slopes = {"tsmc": 0.1, "esmc": 3.0, "hostsmc": 30.0}
    changed = with_values(params, {"simulation.duration": 0.1, **{
        f"controllers.{c}.sliding_slope": [a] * 6 for c, a in slopes.items()}}, "test")
    gains = resolve_gains(changed)
    assert gains["alpha"] == params.controllers.sliding_slope
    for controller, slope in {**slopes, "boundary_layer": 10.0}.items():
        assert gains.get(controller, {}).get("alpha", gains["alpha"]) == [slope] * 6
        log = simulate_run(params=changed, controller_name=controller, condition_name="uncertain",
                           gains=gains).log
        expected = slope * (log.q - log.q_d) + (log.velocity_estimate - log.qdot_d)
        np.testing.assert_allclose(log.sliding, expected, rtol=0, atol=1e-12)


def test_a_reaching_target_raises_each_gain_for_its_own_surface(params) -> None:
    """With a reaching time t_r, K_ω = max(m·Γ, Γ + |S(0)|/t_r) (and K_B likewise with δ) where
    S(0) = α e(0) − q̇_d(0) is the controller's own surface's: by hand from the bounds."""
    from stsmc.pipeline.control.reference import Reference

    changed = with_values(params, {"controllers.reaching_time": 0.05,
                                   "controllers.tsmc.sliding_slope": [30.0] * 6}, "test")
    gains = resolve_gains(changed)
    reference = Reference(changed.reference)
    start = reference(0.0)
    gamma, delta = np.array(gains["bounds"]["gamma"]), np.array(gains["bounds"]["residual"])
    for controller, slope, bound, margin in (
            ("tsmc", 30.0, gamma, changed.controllers.tsmc.gain_margin),
            ("esmc", 10.0, delta, changed.controllers.esmc.gain_margin)):
        s0 = np.abs(slope * np.asarray(reference.initial_error) - start.v)
        expected = np.maximum(margin * bound, bound + s0 / 0.05)
        np.testing.assert_allclose(gains[controller]["switching_gain"], expected, rtol=1e-12)
    assert gains["tsmc"]["alpha"] == [30.0] * 6 and "alpha" not in gains["esmc"]


def test_slow_slopes_and_simulink_steps_design_finite_gains(params) -> None:
    """α = 0.1 1/s and Ts = 20 ms, with the reaching-time rule: every gain finite and positive;
    the rule raises K for the smaller |S(0)| of the slower surface no more than for α = 10."""
    slow = with_values(params, {"controllers.sliding_slope": [0.1] * 6,
                                "simulation.control_period": 0.02,
                                "controllers.reaching_time": 0.5}, "test")
    fast = with_values(slow, {"controllers.sliding_slope": [10.0] * 6}, "test")
    slow_gains, fast_gains = resolve_gains(slow), resolve_gains(fast)
    for controller, name in (("tsmc", "switching_gain"), ("esmc", "switching_gain"),
                             ("hostsmc", "root_gain"), ("hostsmc", "integral_gain")):
        values = np.array(slow_gains[controller][name])
        assert np.all(np.isfinite(values) & (values > 0)), (controller, name)
        assert np.all(values <= np.array(fast_gains[controller][name]))
    # δ = μ·L·Ts: the observer's residual bound grows with Ts, 20× from 1 ms
    np.testing.assert_allclose(np.array(slow_gains["bounds"]["residual"]),
                               20 * np.array(resolve_gains(params)["bounds"]["residual"]), rtol=1e-12)


# --------------------------------------------------------------------------------- scenarios


def with_factors(raw: dict, factors: dict) -> dict:
    data = copy.deepcopy(raw)
    data["sweep"]["factors"].update(factors)
    return data


def test_fixed_mechanism_factors_leave_the_other_factors_of_every_scenario(params, raw) -> None:
    """Fixed factors span no dimension of the Sobol cube: scenario i keeps every other factor's
    value and its own signs and noise; the mechanisms reach its parameters."""
    from stsmc.pipeline.studies.scenarios import scenario

    changed = params_from_dict(with_factors(raw, {
        "duration": 20.0, "computation_delay": 2, "actuator_lag": 0.0005,
        "esmc_sliding_slope": 0.1}), source="x")
    for index in (0, 3):
        before, after = scenario(params, index), scenario(changed, index)
        assert {k: v for k, v in after.factors.items() if k in before.factors} == before.factors
        assert after.seed == before.seed
        assert after.params.reference == before.params.reference
        sim = after.params.simulation
        assert (sim.duration, sim.computation_delay, sim.actuator_lag) == (20.0, 2, 0.0005)
        assert after.params.controllers.bounds.horizon == 20.0  # stretched to the 20 s run
        assert sim.max_step <= 1.25 * 0.0005  # the lag's RK3 step rule
        assert after.params.controllers.esmc.sliding_slope == [0.1] * 6
        assert after.params.controllers.tsmc.sliding_slope is None


def test_a_lag_drawn_below_the_floor_is_no_lag(params, raw) -> None:
    from stsmc.pipeline.studies.scenarios import scenario

    changed = params_from_dict(with_factors(raw, {"actuator_lag": 5e-5}), source="x")
    setup = scenario(changed, 0)
    assert setup.params.simulation.actuator_lag == 0.0
    assert setup.factors["actuator_lag"] == 0.0  # the table records what was simulated
    assert setup.params.simulation.max_step == scenario(params, 0).params.simulation.max_step


def test_the_tune_search_takes_a_controller_s_own_slope(params, raw) -> None:
    """Absent, nothing changes; present and never null, it replaces the shared α for that
    controller (which then cannot move its runs); present with null among its values, both."""
    import pandas as pd

    from stsmc.pipeline.studies.scenarios import apply_design, present_design_factors
    from stsmc.pipeline.studies.tune.run import rule_design, search_space

    trials = pd.read_parquet(RESULTS / "tune" / "trials.parquet")
    for controller, rows in trials.groupby("controller"):  # what the committed tune searched
        searched = {c.removeprefix("design_") for c in rows.columns
                    if c.startswith("design_") and rows[c].notna().any()}
        assert set(present_design_factors(controller, params.sweep.factors)) == searched
        assert set(rule_design(params, controller)) == searched
    assert "tsmc_sliding_slope" not in search_space(params, "tsmc")[0]
    own = params_from_dict(with_factors(raw, {
        "tsmc_sliding_slope": {"distribution": "log_uniform", "low": 0.1, "high": 50.0},
        "esmc_sliding_slope": {"distribution": "choice", "values": [None, 0.5]}}), source="x")
    tsmc_space = search_space(own, "tsmc")[0]
    assert "tsmc_sliding_slope" in tsmc_space and "sliding_slope" not in tsmc_space
    assert {"esmc_sliding_slope", "sliding_slope"} <= set(search_space(own, "esmc")[0])
    assert present_design_factors("hostsmc", own.sweep.factors) == \
        present_design_factors("hostsmc", params.sweep.factors)
    assert rule_design(own, "tsmc")["tsmc_sliding_slope"] is None  # the file's: shared
    section = own.to_dict()["controllers"]
    apply_design(section, {"tsmc_sliding_slope": 2.0, "esmc_sliding_slope": None})
    assert section["tsmc"]["sliding_slope"] == [2.0] * 6 and section["esmc"]["sliding_slope"] is None


# --------------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(("edits", "words"), [
    ({"simulation.computation_delay": -1}, ("simulation.computation_delay", "≥ 0")),
    ({"simulation.computation_delay": 1.5}, ("simulation.computation_delay", "integer")),
    ({"simulation.computation_delay": 3}, ("simulation.computation_delay", "≤ 2")),
    ({"simulation.computation_delay": True}, ("simulation.computation_delay", "integer")),
    ({"simulation.actuator_lag": -0.001}, ("simulation.actuator_lag", "≥ 0")),
    ({"simulation.actuator_lag": 0.2}, ("simulation.actuator_lag", "≤ 0.1")),
    ({"simulation.actuator_lag": 5e-5}, ("simulation.actuator_lag", "0 (none) or ≥ 0.0001")),
    ({"simulation.actuator_lag": 0.0005}, ("simulation.max_step", "≤ 1.25 × simulation.actuator_lag")),
    ({"simulation.actuator_delay": 1}, ("unknown key 'simulation.actuator_delay'",)),
    ({"controllers.sliding_slope": [0.0] * 6}, ("controllers.sliding_slope[0]", "> 0")),
    ({"controllers.tsmc.sliding_slope": [-1.0] * 6}, ("controllers.tsmc.sliding_slope[0]", "> 0")),
    ({"controllers.esmc.sliding_slope": [1.0] * 5}, ("controllers.esmc.sliding_slope", "6 entries")),
    ({"controllers.hostsmc.sliding_slope": "fast"}, ("controllers.hostsmc.sliding_slope", "a list")),
    ({"sweep.factors.computation_delay": {"distribution": "uniform", "low": 0, "high": 2}},
     ("sweep.factors.computation_delay", "a fixed value or a choice")),
    ({"sweep.factors.computation_delay": {"distribution": "choice", "values": [0, 1.5]}},
     ("sweep.factors.computation_delay.values[1]", "integer")),
    ({"sweep.factors.actuator_lag": {"distribution": "uniform", "low": -0.01, "high": 0.02}},
     ("sweep.factors.actuator_lag.low", "≥ 0")),
    ({"sweep.factors.duration": {"distribution": "uniform", "low": 1.0, "high": 20.0}},
     ("sweep.factors.duration", "steady_state_from_s", "≥ 1.004")),
    ({"sweep.factors.duration": 0.0}, ("sweep.factors.duration", "> 0")),
    ({"sweep.factors.tsmc_sliding_slope": {"distribution": "uniform", "low": None, "high": 5.0}},
     ("sweep.factors.tsmc_sliding_slope", "takes numbers")),
    ({"sweep.factors.hostsmc_sliding_slope": 0.0}, ("sweep.factors.hostsmc_sliding_slope", "> 0")),
])
def test_bad_mechanism_values_are_one_line_errors(raw, edits, words) -> None:
    with pytest.raises(ParamsError) as excinfo:
        params_from_dict(edited(raw, edits), source="bad.yaml")
    message = str(excinfo.value)
    assert "\n" not in message and message.startswith("bad.yaml")
    for word in words:
        assert word in message, message


@pytest.mark.parametrize("edits", [
    {"simulation.computation_delay": -1},
    {"simulation.actuator_lag": 0.5},
    {"controllers.tsmc.sliding_slope": [0.0] * 6},
])
def test_the_command_line_refuses_them_in_one_line_with_exit_2(raw, tmp_path, edits) -> None:
    from stsmc.cli.main import app

    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(edited(raw, edits)), encoding="utf-8")
    result = CliRunner().invoke(app, ["run", "--params", str(path), "--duration", "0.1",
                                      "--out", str(tmp_path / "logs"), "-j", "1"])
    assert result.exit_code == 2, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    assert "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1, result.output
    assert str(path) in result.output


def test_the_claims_read_a_null_choice_back_from_the_table() -> None:
    """A choice with null (a controller's own α left to the shared one) comes back from Parquet
    as None or NaN; "what decides a claim" bins it as the choice's null value."""
    from stsmc.pipeline.studies.sweep.factors import _choice_index

    values = [None, 1.0, 5.0]
    assert [_choice_index(values, v) for v in (None, float("nan"), 1.0, 5.0)] == [0, 0, 1, 2]
    with pytest.raises(ValueError):
        _choice_index([1.0, 5.0], float("nan"))  # no null among the values: a foreign table

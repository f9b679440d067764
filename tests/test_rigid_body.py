"""The compiled nominal model against Drake, the compiled control step against the Python one,
and every logged torque of a compiled run rebuilt from the log by method §4's laws with Drake's
model terms (the controller at the plant's cost, the laws unchanged)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stsmc.models.puma560 import GEAR_RATIO, DrakeDynamics, PlantVariation
from stsmc.models.rigid_body import CompiledDynamics, KinematicTree
from stsmc.pipeline.config import with_duration
from stsmc.pipeline.control import make_controller
from stsmc.pipeline.control.compiled import (
    RECORD_CHANNELS,
    SLIDING,
    TORQUE,
    VELOCITY_ESTIMATE,
)
from stsmc.pipeline.control.registry import BUILTIN_NAMES
from stsmc.pipeline.interfaces import ReferenceSample, RunBuffers
from stsmc.pipeline.sim.drake import simulate_run

REPO = Path(__file__).resolve().parents[1]
# Both sides compute the same sums in another order (recursive Newton–Euler vs Drake's own
# recursions); 1e-12 relative to the term's size is ~5 000 ulp, far above the round-off seen
# (≤ 2e-14) and far below any modelling error (a wrong inertia entry moves M by ≥ 1e-6).
RELATIVE = 1e-12
UNCERTAIN = PlantVariation(payload_mass=2.0, payload_com=(0.0, 0.0, 0.05),
                           payload_inertia=(0.002, 0.003, 0.004), link_mass_scale=1.1)


def random_states(count: int, seed: int):
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (count, 6)), rng.uniform(-3.0, 3.0, (count, 6))


def relative_error(ours: np.ndarray, drake: np.ndarray) -> float:
    return float(np.abs(ours - drake).max() / np.abs(drake).max())


@pytest.mark.parametrize("variation", [None, UNCERTAIN], ids=["nominal", "uncertain"])
def test_compiled_terms_match_drake_on_1000_random_states(variation):
    drake = DrakeDynamics(variation=variation)
    compiled = CompiledDynamics.from_plant(drake.plant)
    q, v = random_states(1000, seed=1)
    batch = compiled.terms_batch(q, v)
    accelerations = np.random.default_rng(2).uniform(-20.0, 20.0, (1000, 6))
    for k in range(1000):
        expected = drake.terms(q[k], v[k])
        one = compiled.terms(q[k], v[k])
        for name, ours, theirs, batched in zip(expected._fields, one, expected, batch):
            assert relative_error(ours, theirs) <= RELATIVE, (name, k)
            np.testing.assert_array_equal(batched[k], ours)  # the same kernel, bit for bit
        tau = expected.mass_matrix @ accelerations[k] + expected.coriolis + expected.gravity
        assert relative_error(compiled.inverse_dynamics(q[k], v[k], accelerations[k]), tau) <= RELATIVE
        np.testing.assert_array_equal(one.mass_matrix, one.mass_matrix.T)


def test_tree_reads_the_plant_rotor_inertia_payload_and_gravity():
    nominal = KinematicTree.from_plant(DrakeDynamics().plant)
    np.testing.assert_allclose(nominal.rotor_inertia, DrakeDynamics().rotor_inertias(), rtol=0, atol=0)
    np.testing.assert_array_equal(nominal.gravity, [0.0, 0.0, -9.81])
    heavy = KinematicTree.from_plant(DrakeDynamics(variation=UNCERTAIN).plant)
    # the payload (welded to link 6) joins link 6's group: 1.1 × 0.09 kg + 2 kg
    assert heavy.mass[5] == pytest.approx(1.1 * 0.09 + 2.0, rel=1e-12)
    np.testing.assert_allclose(heavy.mass[1:5], 1.1 * nominal.mass[1:5], rtol=1e-12)


def test_tree_refuses_what_it_cannot_represent():
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import PrismaticJoint, SpatialInertia, UnitInertia

    plant = MultibodyPlant(0.0)
    body = plant.AddRigidBody("slider", SpatialInertia(1.0, np.zeros(3), UnitInertia(1, 1, 1)))
    plant.AddJoint(PrismaticJoint("p", plant.world_frame(), body.body_frame(), [1.0, 0.0, 0.0]))
    plant.Finalize()
    with pytest.raises(ValueError, match="only revolute joints"):
        KinematicTree.from_plant(plant)
    from stsmc.models.puma560 import add_puma

    plant = MultibodyPlant(0.0)
    add_puma(plant)
    plant.get_mutable_joint(plant.GetJointByName("j2").index()).set_default_damping(1.0)
    plant.Finalize()
    with pytest.raises(ValueError, match="damping"):
        KinematicTree.from_plant(plant)


@pytest.mark.parametrize("limited", [False, True], ids=["free", "torque-limited"])
@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_compiled_step_equals_python_step(gains, name, limited):
    """The same inputs through `step()` (Python, M·a + bias from the model's terms) and through
    the compiled per-step kernel (inverse dynamics): the laws are the same functions, so S and
    x̂₂ are bit-identical while the torques agree to round-off (RELATIVE, as above). With a
    40 N·m limit most steps clip, so the observer's solved a₀ is compared too."""
    model = CompiledDynamics.from_plant(DrakeDynamics().plant)
    limit = 40.0 if limited else None
    python = make_controller(name, model, gains, torque_limit=limit)
    compiled = make_controller(name, model, gains, torque_limit=limit)
    steps = 300
    t = np.arange(steps) * 1e-3
    rng = np.random.default_rng(3)
    q_d = 0.3 * np.sin(np.outer(t, np.arange(1, 7))) + 0.2
    reference = np.stack([q_d, np.gradient(q_d, t, axis=0), np.zeros_like(q_d)])
    q = q_d + 1e-3 * rng.standard_normal(q_d.shape)  # open loop: the same q for both
    python.reset(q[0])
    compiled.reset(q[0])
    run = RunBuffers(times=np.zeros(steps), record=np.zeros((steps, RECORD_CHANNELS, 6)),
                     reference=np.ascontiguousarray(reference), noise=np.zeros((0, 6)),
                     resolution=np.zeros(6), max_joint_error=3.0, max_torque=np.inf)
    step = compiled.compiled_step(run)
    for k in range(steps):
        out = python.step(t[k], q[k], ReferenceSample(*reference[:, k]))
        assert step(k, t[k], np.concatenate([q[k], np.zeros(6)]))
        np.testing.assert_array_equal(run.record[k, SLIDING], out.sliding)
        np.testing.assert_array_equal(run.record[k, VELOCITY_ESTIMATE], out.velocity_estimate)
        assert relative_error(run.record[k, TORQUE], out.tau) <= RELATIVE
        # keep the two on the same states: the compiled side's τ differs by round-off only,
        # and (torque-limited) its observer saw that τ; copy its states over
        python.state[:] = compiled.state
    if limited:
        assert np.abs(run.record[:, TORQUE]).max() == pytest.approx(40.0)


def spec_torque(name: str, log, a_d: np.ndarray, gains, model: DrakeDynamics) -> np.ndarray:
    """τ_k rebuilt from the log's own signals by method §4, with Drake's M₀, C₀·v, g₀: the
    test's oracle, written from docs/method.md, not from the package's code."""
    alpha = np.asarray(gains["alpha"])
    g = gains[name]
    if name == "computed_torque":  # its logged S has slope ω (method §11 baselines)
        alpha = np.asarray(g["bandwidth"])
    Ts = log.control_period
    velocity = log.velocity_estimate
    e = log.q - log.q_d
    S = alpha * e + (velocity - log.qdot_d)
    assert np.allclose(S, log.sliding, rtol=0, atol=1e-13)
    acceleration = a_d - alpha * (velocity - log.qdot_d)
    if name == "computed_torque":  # q̈_d − K_d(x̂₂ − q̇_d) − K_p e, K_p = ω², K_d = 2ω
        acceleration = a_d - 2.0 * alpha * (velocity - log.qdot_d) - alpha**2 * e
    elif name == "boundary_layer":  # TSMC with sat(S/φ)
        switch = np.clip(log.sliding / np.asarray(g["layer_width"]), -1.0, 1.0)
        acceleration = acceleration - np.asarray(g["switching_gain"]) * switch
    elif name == "tsmc":
        acceleration = acceleration - np.asarray(g["switching_gain"]) * np.sign(log.sliding)
    elif name == "esmc":
        acceleration = acceleration - log.z3 - np.asarray(g["switching_gain"]) * np.sign(log.sliding)
    else:
        # Λ(k) = −Ts K Σ_{j<k} sgn S_j (eq. 24, Euler from Λ(0) = 0)
        steps = -Ts * np.asarray(g["integral_gain"]) * np.sign(log.sliding)
        twisting = np.vstack([np.zeros(6), np.cumsum(steps, axis=0)[:-1]])
        acceleration = (acceleration - log.z3
                        - np.asarray(g["root_gain"]) * np.sqrt(np.abs(log.sliding)) * np.sign(log.sliding)
                        + twisting)
    tau = np.empty_like(log.tau)
    for k in range(len(log.t)):
        terms = model.terms(log.q[k], velocity[k])
        tau[k] = terms.mass_matrix @ acceleration[k] + terms.coriolis + terms.gravity
    return tau


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_logged_torque_is_spec_law_with_drake_terms(params, gains, name):
    """A compiled run (uncertain, 0.5 s, reaching phase included): every τ_k is the method §4 (§11)
    law
    of the logged (q, q_d, q̇_d, x̂₂, ẑ₃, S) on Drake's own model terms, to RELATIVE of |τ|."""
    from stsmc.pipeline.control.reference import Reference

    short = with_duration(params, 0.5)
    log = simulate_run(params=short, controller_name=name, condition_name="uncertain",
                       gains=gains, metadata={}, true_uncertainty=False).log
    a_d = Reference(short.reference)(np.arange(len(log.t)) * short.simulation.control_period).a
    rebuilt = spec_torque(name, log, a_d, gains, DrakeDynamics())
    assert np.abs(rebuilt - log.tau).max() <= RELATIVE * np.abs(log.tau).max()


def test_compiled_run_steps_once_per_period_in_order(params, gains):
    log = simulate_run(params=with_duration(params, 0.2), controller_name="hostsmc",
                       condition_name="uncertain", gains=gains, metadata={}).log
    # t_k as Drake's periodic event gives it: k·Ts up to the float rounding of k·Ts
    np.testing.assert_allclose(log.t, np.arange(200) * 1e-3, rtol=0, atol=1e-12)


def test_compiled_code_comes_from_the_disk_cache_in_a_new_process():
    """Compile time is paid once per machine, not per process or sweep task: a second fresh
    process finds every kernel of a run in numba's disk cache (no compilation)."""
    script = (
        "from stsmc.pipeline.config import load_params, with_duration\n"
        "from stsmc.pipeline.control.design import resolve_gains\n"
        "from stsmc.pipeline.sim.drake import simulate_run\n"
        "from stsmc.pipeline.control.compiled import control_step\n"
        "p = with_duration(load_params('params.yaml'), 0.01)\n"
        "simulate_run(params=p, controller_name='hostsmc', condition_name='uncertain',"
        " gains=resolve_gains(p), metadata={})\n"
        "print(sum(control_step.stats.cache_misses.values()), sum(control_step.stats.cache_hits.values()))\n"
    )
    for _ in range(2):  # the first may compile (a fresh clone); the second must not
        done = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True,
                              text=True, check=True)
    misses, hits = (int(x) for x in done.stdout.split())
    assert misses == 0 and hits >= 1, done.stdout


def test_measurement_is_noise_then_encoder_rounding():
    """What the controllers measure (`Measurement`, i.e. the compiled step's `measure`), against
    the definition written here in numpy: q + noise_k, then rounded to the nearest multiple of
    the encoder's resolution — bit for bit, with each alone and both, and the seeded noise."""
    from stsmc.pipeline.config import MeasurementConfig
    from stsmc.pipeline.sim.run import Measurement

    q = np.random.default_rng(4).uniform(-2.0, 2.0, (50, 6))
    resolution = 2.0 * np.pi / (1000 * np.abs(np.array(GEAR_RATIO)))
    for noise_std, quantization in ((1e-4, "none"), (0.0, "encoder"), (1e-4, "encoder")):
        config = MeasurementConfig(noise_std=noise_std, quantization=quantization, encoder_counts=1000)
        measured = Measurement(config, steps=50, seed=5)
        noise = (np.random.default_rng(np.random.SeedSequence(5)).normal(0.0, noise_std, (50, 6))
                 if noise_std else np.zeros((50, 6)))
        for k in range(50):
            expected = q[k] + noise[k] if noise_std else q[k]
            if quantization == "encoder":
                expected = np.round(expected / resolution) * resolution
            np.testing.assert_array_equal(measured(k, q[k]), expected)


def test_state_read_from_the_plant_context_is_the_input_port_value(params, gains, monkeypatch):
    """The adapter reads x from the plant's context (no port evaluation per step): the run is
    bit-identical to one that evaluates its input port."""
    from stsmc.pipeline.sim.drake import ControllerAdapter

    short = with_duration(params, 0.3)
    direct = simulate_run(params=short, controller_name="hostsmc", condition_name="uncertain",
                          gains=gains, metadata={}).log
    monkeypatch.setattr(ControllerAdapter, "read_state_from", lambda self, context: None)
    through_port = simulate_run(params=short, controller_name="hostsmc", condition_name="uncertain",
                                gains=gains, metadata={}).log
    for name in ("t", "q", "qdot", "tau", "sliding", "z3", "lambda_true"):
        np.testing.assert_array_equal(getattr(direct, name), getattr(through_port, name))

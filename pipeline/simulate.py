"""Closed-loop simulation of one run (one controller × one condition) with Drake (SPEC §3).

The diagram is: the true PUMA 560 `MultibodyPlant` (continuous, integrated by Drake's
Simulator), a `SymbolicVectorSystem` for the uncertain condition's friction and disturbance
(−F(q̇) − τ_d(t) as a generalized force; Drake has no Coulomb joint friction), and one
adapter `LeafSystem` that calls the controller from a periodic discrete update every Ts and
holds its torque (zero-order hold). The controller only sees the measured q and its own
nominal model; the adapter also records the true state and λ for the log.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import Variable, sin, tanh
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import SymbolicVectorSystem

from stsmc.models.puma560 import (
    GEAR_RATIO,
    DrakeDynamics,
    PlantVariation,
    build_plant,
    output_position,
)
from stsmc.pipeline.config import MeasurementConfig, Params, UncertaintyConfig
from stsmc.pipeline.interfaces import (
    Controller,
    ControlStep,
    DynamicsTerms,
    ReferenceSample,
    RunLog,
)
from stsmc.pipeline.reference import Reference

NUM_JOINTS = 6
# EventStatus values are plain C++ values copied on return: made once, not once per step
_SUCCEEDED = EventStatus.Succeeded()
_DID_NOTHING = EventStatus.DidNothing()


def plant_variation(condition: UncertaintyConfig) -> PlantVariation:
    """The true plant's rigid-body difference from the nominal model (the Δ of eq. 1–3)."""
    return PlantVariation(
        payload_mass=condition.payload_mass,
        payload_com=tuple(condition.payload_com),
        payload_inertia=tuple(condition.payload_inertia),
        link_mass_scale=condition.link_mass_scale,
    )


class JointForces:
    """Friction and disturbance of a condition, in numpy (for λ and the gain bounds).

    F(q̇) = B q̇ + F_c tanh(q̇ / v_s) (link side) and τ_d(t) = A sin(2π f t + φ); the plant
    receives −F(q̇) − τ_d(t) as an applied generalized force (eq. 1 puts both on the
    left-hand side with τ)."""

    def __init__(self, condition: UncertaintyConfig):
        self.viscous = np.asarray(condition.viscous_friction, dtype=float)
        self.coulomb = np.asarray(condition.coulomb_friction, dtype=float)
        self.smoothing = float(condition.coulomb_smoothing_velocity)
        self.amplitude = np.asarray(condition.disturbance_amplitude, dtype=float)
        self.omega = 2.0 * np.pi * np.asarray(condition.disturbance_frequency, dtype=float)
        self.phase = np.asarray(condition.disturbance_phase, dtype=float)
        self.any = bool(self.viscous.any() or self.coulomb.any() or self.amplitude.any())

    def friction(self, v: np.ndarray) -> np.ndarray:
        return self.viscous * v + self.coulomb * np.tanh(v / self.smoothing)

    def disturbance(self, t: float) -> np.ndarray:
        return self.amplitude * np.sin(self.omega * t + self.phase)

    def symbolic_system(self) -> SymbolicVectorSystem:
        """The same forces as a Drake system (evaluated in C++ inside the integrator)."""
        t = Variable("t")
        x = [Variable(f"x{i}") for i in range(2 * NUM_JOINTS)]
        out = []
        for i in range(NUM_JOINTS):
            v = x[NUM_JOINTS + i]
            friction = self.viscous[i] * v + self.coulomb[i] * tanh(v / self.smoothing)
            disturbance = self.amplitude[i] * sin(self.omega[i] * t + self.phase[i])
            out.append(-(friction + disturbance))
        # SymbolicVectorSystem asserts on an empty state when the integrator asks for its
        # derivatives; one dummy state with zero derivative keeps it a pure function of (t, x).
        dummy = Variable("unused")
        return SymbolicVectorSystem(time=t, state=[dummy], dynamics=[0.0 * dummy], input=x, output=out)


class TrueUncertainty:
    """The true lumped uncertainty λ = q̈_true − M₀⁻¹(q)(τ − C₀(q, q̇)q̇ − g₀(q)) (eq. 3), at the
    true state and the applied torque (λ depends on τ when M ≠ M₀, e.g. with a payload).

    Computed after the simulation from the recorded samples, with the model terms from Drake
    per sample and all the 6×6 solves in one batched numpy call. M₀(q) and g₀(q) depend on q
    only, so when `nominal_terms` (the controller's own model calls) holds them at exactly the
    recorded q they are reused, not recomputed; C₀(q, q̇)q̇ needs the true q̇, which the
    controller never sees, so it is always computed here."""

    def __init__(self, nominal: DrakeDynamics, true: DrakeDynamics, forces: JointForces):
        self.nominal, self.true, self.forces = nominal, true, forces
        self.nominal_terms: NominalTermsRecorder | None = None

    def __call__(self, t: np.ndarray, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        applied = -self.forces.friction(v) - self.forces.disturbance(t[:, None])
        state = np.hstack([q, v])
        true_mass, true_gravity_force, true_bias = _plant_terms(self.true, state)
        nominal_mass, nominal_gravity_force = self._nominal_position_terms(q)
        if nominal_mass is None:
            nominal_mass, nominal_gravity_force, nominal_bias = _plant_terms(self.nominal, state)
        else:
            nominal_bias = _bias_terms(self.nominal, state)
        mass = np.stack([true_mass, nominal_mass])
        rhs = np.stack([true_gravity_force - true_bias, nominal_gravity_force - nominal_bias])  # −C q̇ − g
        rhs += tau
        rhs[0] += applied
        accel = np.linalg.solve(mass, rhs[..., None])[..., 0]
        return accel[0] - accel[1]

    def _nominal_position_terms(self, q: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """(M₀(q), g₀ force = −g₀(q)) from the controller's calls, or (None, None) unless its
        first len(q) calls were at exactly the recorded q (then they are the very numbers a
        fresh call would give)."""
        recorder = self.nominal_terms
        if recorder is None or len(recorder.positions) < len(q):
            return None, None
        n = len(q)
        if not np.array_equal(np.array(recorder.positions[:n]), q):
            return None, None
        return np.array(recorder.mass_matrices[:n]), -np.array(recorder.gravities[:n])


def _plant_terms(model: DrakeDynamics, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, g force, C q̇) at every row of `state` = (q, q̇), on the plant directly (not
    model.terms: this loop is ~10⁴ samples per run)."""
    plant, context = model.plant, model.context
    set_state, mass_matrix = plant.SetPositionsAndVelocities, plant.CalcMassMatrix
    bias, gravity = plant.CalcBiasTerm, plant.CalcGravityGeneralizedForces
    masses, gravities, biases = [], [], []
    for x in state:
        set_state(context, x)
        masses.append(mass_matrix(context))
        gravities.append(gravity(context))
        biases.append(bias(context))
    return np.array(masses), np.array(gravities), np.array(biases)


def _bias_terms(model: DrakeDynamics, state: np.ndarray) -> np.ndarray:
    """C(q, q̇)q̇ at every row of `state` = (q, q̇)."""
    plant, context = model.plant, model.context
    set_state, bias = plant.SetPositionsAndVelocities, plant.CalcBiasTerm
    biases = []
    for x in state:
        set_state(context, x)
        biases.append(bias(context))
    return np.array(biases)


class NominalTermsRecorder:
    """The controller's nominal `DynamicsModel`, keeping what each `terms` call returned for
    M₀(q) and g₀(q) (and the q it was called at), for `TrueUncertainty` to reuse: ≈ 4 µs of
    Drake calls saved per sample for ≈ 0.3 µs here. q is kept by reference (no copy); a
    caller that reused its buffer would only make the reuse check fail, never give wrong λ."""

    def __init__(self, model: DrakeDynamics):
        self.model = model
        self.num_joints = model.num_joints
        self.positions: list[np.ndarray] = []
        self.mass_matrices: list[np.ndarray] = []
        self.gravities: list[np.ndarray] = []

    def terms(self, q: np.ndarray, v: np.ndarray) -> DynamicsTerms:
        terms = self.model.terms(q, v)
        self.positions.append(q)
        self.mass_matrices.append(terms.mass_matrix)
        self.gravities.append(terms.gravity)
        return terms

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return self.model.forward_dynamics(q, v, tau)


class Measurement:
    """q as the controllers measure it (SPEC §2, beyond the paper): the true q plus seeded
    Gaussian noise, then rounded to the encoder's resolution 2π/(counts·|G_i|) at the joint.
    The noise of every control instant is drawn once, before the run, from
    `SeedSequence(seed)`: the runs of one scenario (same seed) see the same noise. Only the
    controllers' input changes; the divergence check and the log keep the true q."""

    def __init__(self, config: MeasurementConfig, *, steps: int, seed: int):
        self.noise = None
        if config.noise_std > 0.0:
            rng = np.random.default_rng(np.random.SeedSequence(seed))
            self.noise = rng.normal(0.0, config.noise_std, size=(steps, NUM_JOINTS))
        self.resolution = None
        if config.quantization == "encoder":
            self.resolution = 2.0 * np.pi / (config.encoder_counts * np.abs(np.array(GEAR_RATIO)))

    @property
    def is_exact(self) -> bool:
        return self.noise is None and self.resolution is None

    def __call__(self, k: int, q: np.ndarray) -> np.ndarray:
        if self.noise is not None:
            q = q + self.noise[k]
        if self.resolution is not None:
            q = np.round(q / self.resolution) * self.resolution
        return q


@dataclass
class RunOutcome:
    log: RunLog
    wall_time: float  # s, simulation + recording + λ (not the log write)
    status: str  # "ok" or "diverged"
    message: str


class _Recorder:
    """Every control step as it happened: (t, plant state, ControlStep), appended per step
    (cheaper in the 1 kHz loop than writing rows into arrays) and stacked into arrays at the end.
    Nothing recorded is mutated later: the state comes from a fresh `Eval` and controllers
    return new arrays each step."""

    def __init__(self, steps: int):
        self.capacity = steps
        self.times: list[float] = []
        self.states: list[np.ndarray] = []
        self.steps: list[ControlStep] = []

    @property
    def count(self) -> int:
        return len(self.times)

    def stack(self, name: str) -> np.ndarray:
        if not self.steps:
            return np.zeros((0, NUM_JOINTS))
        return np.array([getattr(step, name) for step in self.steps], dtype=float)

    @property
    def has_observer(self) -> bool:
        return bool(self.steps) and self.steps[0].z1 is not None


class ControllerAdapter(LeafSystem):
    """Calls the controller from a periodic discrete update only, never from an output:
    Drake may evaluate outputs any number of times, but updates once per Ts."""

    def __init__(
        self,
        *,
        controller: Controller,
        reference: Reference,
        control_period: float,
        steps: int,
        max_joint_error: float,
        max_torque: float,
        measurement: Measurement | None = None,
    ):
        super().__init__()
        self._controller = controller
        self._measure = None if measurement is None or measurement.is_exact else measurement
        self._control_period = control_period
        self._max_joint_error = max_joint_error
        self._max_torque = max_torque
        # q_d, q̇_d, q̈_d of every control instant, computed once (not per step)
        self._reference = reference(np.arange(steps) * control_period)
        self.recorder = _Recorder(steps)
        self.failure: str | None = None
        self._state_port = self.DeclareVectorInputPort("plant_state", 2 * NUM_JOINTS)
        self._tau_index = self.DeclareDiscreteState(NUM_JOINTS)
        self.DeclarePeriodicDiscreteUpdateEvent(control_period, 0.0, self._update)
        self.DeclareStateOutputPort("tau", self._tau_index)

    def _update(self, context, discrete_state) -> EventStatus:
        t = context.get_time()
        rec = self.recorder
        k = len(rec.times)
        if k >= rec.capacity:  # past the requested duration: hold the last torque
            return _DID_NOTHING
        x = self._state_port.Eval(context)
        q = x[:NUM_JOINTS]
        reference = self._reference
        ref = ReferenceSample(reference.q[k], reference.v[k], reference.a[k])
        measured = q if self._measure is None else self._measure(k, q)
        step: ControlStep = self._controller.step(t, measured, ref)
        tau = step.tau
        rec.times.append(t)
        rec.states.append(x)
        rec.steps.append(step)
        # NaN fails both comparisons, so a non-finite state or torque is caught here too
        if not (
            np.abs(q - ref.q).max() <= self._max_joint_error and np.abs(tau).max() <= self._max_torque
        ):
            self.failure = self._describe_failure(t, q, ref.q, tau)
            return EventStatus.ReachedTermination(self, self.failure)
        discrete_state.set_value(tau)  # the only discrete group (one call, not two)
        return _SUCCEEDED

    def release(self) -> None:
        """Drop what the run recorded and holds. The adapter itself is never freed: its bound
        update callback, held by Drake's C++ event, makes a cycle the garbage collector cannot
        see (measured: ≈ 10 MB kept per 10 s run, which a sweep's worker would accumulate)."""
        self.recorder = _Recorder(0)
        self._controller = self._measure = self._reference = None

    def reference_rows(self, count: int) -> ReferenceSample:
        return ReferenceSample(*(array[:count] for array in self._reference))

    def _describe_failure(self, t: float, q: np.ndarray, q_d: np.ndarray, tau: np.ndarray) -> str:
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(q))):
            return f"non-finite state or torque at t = {t:.3f} s"
        error = np.abs(q - q_d)
        if error.max() > self._max_joint_error:
            j = int(error.argmax())
            return (
                f"joint error |q−q_d| of j{j + 1} = {error[j]:.6g} rad exceeds "
                f"{self._max_joint_error:g} rad at t = {t:.3f} s"
            )
        peak = np.abs(tau)
        j = int(peak.argmax())
        return (
            f"torque |τ| of j{j + 1} = {peak[j]:.6g} N·m exceeds {self._max_torque:g} N·m "
            f"at t = {t:.3f} s"
        )


def simulate_run(
    *,
    params: Params,
    controller_name: str,
    condition_name: str,
    gains: dict,
    metadata: dict | None = None,
    progress: Callable[[float], None] | None = None,
    true_uncertainty: bool = True,
) -> RunOutcome:
    """Build the closed-loop diagram for one run, simulate it, and return its log.

    `gains` is the resolved gain set (`stsmc.pipeline.design.resolve_gains`);
    `progress(fraction)` is called about every 0.5 s of simulated time. The log holds the
    control instants t_k = k·Ts, k = 0 … duration/Ts − 1. `true_uncertainty=False` skips
    the true λ of an uncertain run (≈ 0.16 s per 10 s; sweeps do without it): its
    `lambda_true` is then NaN, and every metric built on it is NaN."""
    from stsmc.pipeline.controllers import make_controller

    sim = params.simulation
    duration = sim.duration
    Ts = sim.control_period
    steps = math.floor(duration / Ts + 1e-9)
    condition = params.conditions.get(condition_name)
    reference = Reference(params.reference)

    nominal = DrakeDynamics()  # the controller's own model, never the true plant
    forces = JointForces(condition)
    variation = plant_variation(condition)
    lambda_unknown = not condition.is_nominal and not true_uncertainty
    true_uncertainty = None
    if not condition.is_nominal and not lambda_unknown:
        # λ's nominal side on the controller's own model object: it is only used after the run
        true_uncertainty = TrueUncertainty(nominal, DrakeDynamics(variation=variation), forces)
        # the same model, keeping M₀(q) and g₀(q) of each step for λ
        nominal = true_uncertainty.nominal_terms = NominalTermsRecorder(nominal)
    controller = make_controller(
        controller_name,
        nominal,
        gains,
        torque_limit=params.controllers.torque_limit,
    )

    builder = DiagramBuilder()
    # No SceneGraph: the model has visual geometry only (no contact), and nothing here
    # draws it, so a SceneGraph would only add per-step bookkeeping (≈ 1 µs per step).
    plant = builder.AddSystem(build_plant(variation=variation))
    adapter = builder.AddSystem(
        ControllerAdapter(
            controller=controller,
            reference=reference,
            control_period=Ts,
            steps=steps,
            max_joint_error=sim.divergence.max_joint_error,
            max_torque=sim.divergence.max_torque,
            measurement=Measurement(sim.measurement, steps=steps, seed=sim.seed),
        )
    )
    builder.Connect(plant.get_state_output_port(), adapter.get_input_port(0))
    builder.Connect(adapter.get_output_port(0), plant.get_actuation_input_port())
    if forces.any:
        force_system = builder.AddSystem(forces.symbolic_system())
        builder.Connect(plant.get_state_output_port(), force_system.get_input_port(0))
        builder.Connect(force_system.get_output_port(0), plant.get_applied_generalized_force_input_port())
    diagram = builder.Build()

    simulator = Simulator(diagram)
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme=sim.integrator,
            max_step_size=sim.max_step,
            accuracy=sim.accuracy,
            use_error_control=sim.error_control,
            target_realtime_rate=0.0,
            publish_every_time_step=False,
        ),
        simulator,
    )
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    q0 = reference.initial_position()
    plant.SetPositions(plant_context, q0)
    plant.SetVelocities(plant_context, np.zeros(NUM_JOINTS))
    controller.reset(q0)

    status, message = "ok", ""
    start = time.perf_counter()
    simulator.Initialize()
    # Advance in chunks that end on control instants, only to report progress; the
    # integrator stops at every Ts event anyway, so chunking does not change the result.
    chunk_steps = max(1, round(0.5 / Ts))
    k = 0
    try:
        while k < steps and adapter.failure is None:
            k = min(steps, k + chunk_steps)
            simulator.AdvanceTo(k * Ts)
            if progress is not None:
                progress(k / steps)
    except RuntimeError as exc:  # Drake's integrator gives up when the state blows up
        status, message = "diverged", f"integration failed at t = {context.get_time():.3f} s: {exc}"
    if adapter.failure is not None:
        status, message = "diverged", adapter.failure

    rec = adapter.recorder
    n = rec.count
    ref = adapter.reference_rows(n)
    t = np.array(rec.times, dtype=float)
    state = np.array(rec.states, dtype=float).reshape(n, 2 * NUM_JOINTS)
    q, qdot = state[:, :NUM_JOINTS].copy(), state[:, NUM_JOINTS:].copy()
    tau = rec.stack("tau")
    if lambda_unknown:
        lambda_true = np.full_like(q, np.nan)
    elif true_uncertainty is None:  # the certain plant is the nominal model: λ ≡ 0
        lambda_true = np.zeros_like(q)
    else:
        lambda_true = true_uncertainty(t, q, qdot, tau)
    adapter.release()
    wall = time.perf_counter() - start
    log = RunLog(
        t=t,
        q=q,
        q_d=ref.q.copy(),
        qdot=qdot,
        qdot_d=ref.v.copy(),
        tau=tau,
        sliding=rec.stack("sliding"),
        velocity_estimate=rec.stack("velocity_estimate"),
        lambda_true=lambda_true,
        p=output_position(q),
        p_d=output_position(ref.q),
        z1=rec.stack("z1") if rec.has_observer else None,
        z2=rec.stack("z2") if rec.has_observer else None,
        z3=rec.stack("z3") if rec.has_observer else None,
        metadata={
            **(metadata or {}),
            "controller": controller_name,
            "condition": condition_name,
            "duration_s": duration,
            "status": status,
            "message": message,
        },
    )
    return RunOutcome(log=log, wall_time=wall, status=status, message=message)

"""One closed-loop run, whichever engine integrates it (method §3): what Drake's diagram
(`drake`) and the compiled twin (`twin`) share — the run's set-up from the parameters, the
condition's plant variation, friction and disturbance, the drive, the measured q, the true λ,
the run's log and its outcome. Nothing here builds a Drake system.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from stsmc.models.puma560 import GEAR_RATIO, PlantVariation, build_plant, output_position
from stsmc.models.rigid_body import CompiledDynamics, KinematicTree
from stsmc.pipeline.config import (
    MeasurementConfig,
    Params,
    SimulationConfig,
    UncertaintyConfig,
)
from stsmc.pipeline.control.compiled import (
    POSITION,
    RECORD_Z1,
    RECORD_Z2,
    RECORD_Z3,
    SLIDING,
    TORQUE,
    VELOCITY,
    VELOCITY_ESTIMATE,
    measure,
)
from stsmc.pipeline.control.reference import Reference
from stsmc.pipeline.interfaces import RunBuffers, RunLog

NUM_JOINTS = 6


def plant_variation(condition: UncertaintyConfig) -> PlantVariation:
    """The true plant's rigid-body difference from the nominal model (the Δ of eq. 1–3)."""
    return PlantVariation(
        payload_mass=condition.payload_mass,
        payload_com=tuple(condition.payload_com),
        payload_inertia=tuple(condition.payload_inertia),
        link_mass_scale=condition.link_mass_scale,
    )


class JointForces:
    """Friction and disturbance of a condition, in numpy (for λ, the gain bounds and the twin;
    Drake's parts of a run's diagram are `drake.add_friction` and `drake.disturbance_source`).

    F(q̇) = B q̇ + F_c tanh(q̇ / v_s) (link side) and τ_d(t) = A sin(2π f t + φ); the plant
    feels −F(q̇) − τ_d(t) (eq. 1 puts both on the left-hand side with τ)."""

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


class TrueUncertainty:
    """The true lumped uncertainty λ = q̈_true − M₀⁻¹(q)(τ − C₀(q, q̇)q̇ − g₀(q)) (eq. 3), at the
    true state and the applied torque (λ depends on τ when M ≠ M₀, e.g. with a payload).

    Computed after the simulation from the recorded samples: the terms of both models at every
    sample by the compiled kernels (`CompiledDynamics.terms_batch`), all the 6×6 solves in one
    batched numpy call."""

    def __init__(self, nominal: CompiledDynamics, true: CompiledDynamics, forces: JointForces):
        self.nominal, self.true, self.forces = nominal, true, forces

    def __call__(self, t: np.ndarray, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                 actuation: np.ndarray | None = None) -> np.ndarray:
        """λ at the samples; `tau` is the controller's torque, `actuation` the torque the plant
        felt there when a drive delays or lags it (`felt_torque`; None: τ itself)."""
        applied = -self.forces.friction(v) - self.forces.disturbance(t[:, None])
        true_mass, true_coriolis, true_gravity = self.true.terms_batch(q, v)
        nominal_mass, nominal_coriolis, nominal_gravity = self.nominal.terms_batch(q, v)
        mass = np.stack([true_mass, nominal_mass])
        rhs = np.stack([-(true_coriolis + true_gravity), -(nominal_coriolis + nominal_gravity)])
        if actuation is None:
            rhs += tau
        else:  # the true q̈ under the felt torque, the model's under the computed one
            rhs[0] += actuation
            rhs[1] += tau
        rhs[0] += applied
        accel = np.linalg.solve(mass, rhs[..., None])[..., 0]
        return accel[0] - accel[1]


def compiled_model(variation: PlantVariation | None = None) -> CompiledDynamics:
    """The PUMA 560 (nominal, or a true plant) as compiled rigid-body dynamics, read off its
    Drake plant — once per process and variation (`_kinematic_tree`): every run's own model
    holds its own copy of those arrays."""
    tree = _kinematic_tree(variation or PlantVariation())
    return CompiledDynamics(KinematicTree(*(array.copy() for array in tree.arrays())))


@lru_cache(maxsize=8)  # the nominal model, and the last few true plants (λ of a run)
def _kinematic_tree(variation: PlantVariation) -> KinematicTree:
    return KinematicTree.from_plant(build_plant(variation=variation))



@dataclass(frozen=True)
class Actuator:
    """The drive between the controller's torque τ_k and the plant's actuation input (method §13;
    none in the paper's conditions): a computation delay of whole samples, then a first-order
    lag, both in both conditions and both unknown to the gain rules.

    - delay d [samples]: τ_k, computed at t_k, acts over [t_{k+d}, t_{k+d+1}); before t_d the
      drive holds `hold`. In Drake a `DiscreteTimeDelay(Ts, d − 1)`: at each control instant it
      samples the adapter's held output *before* the adapter's own update there (Drake computes
      every update of one instant from the same state), which is τ_{k−1} — one sample's delay
      already; d − 1 more make d.
    - lag T [s]: the felt torque τ_a follows τ_a' = (τ_delayed − τ_a)/T from τ_a(0) = `hold`, in
      Drake a `FirstOrderLowPassFilter` whose continuous state the Simulator integrates with the
      plant's, in the same RK3 stages.
    - hold [N·m]: g₀(q(0)) of the nominal model, the torque the drive held the arm at rest with
      before the run (the controller's model's; exact in the certain condition).
    """

    control_period: float  # s, Ts: the delay's sample period
    delay: int  # samples
    lag: float  # s, time constant; 0 = none
    hold: np.ndarray  # (n,) N·m

    @classmethod
    def of(cls, sim: SimulationConfig, q0: np.ndarray, nominal: CompiledDynamics) -> Actuator:
        zeros = np.zeros(NUM_JOINTS)
        hold = nominal.inverse_dynamics(q0, zeros, zeros) if (
            sim.computation_delay or sim.actuator_lag) else zeros
        return cls(float(sim.control_period), int(sim.computation_delay), float(sim.actuator_lag),
                   np.asarray(hold, dtype=float))

    @property
    def present(self) -> bool:
        """Whether the plant feels anything but τ_k over [t_k, t_{k+1}) (no system otherwise)."""
        return self.delay > 0 or self.lag > 0.0


def felt_torque(tau: np.ndarray, actuation: np.ndarray | None,
                   actuator: Actuator) -> np.ndarray | None:
    """The torque the plant felt just after each control instant t_k, (N, n) [N·m], for the
    true λ; None when that is τ_k itself (no drive). With a lag: its state at t_k (continuous,
    so the reading `actuation` there); with a delay only: τ_{k−d}, `hold` before t_d."""
    if not actuator.present:
        return None
    if actuator.lag > 0.0:
        return np.array(actuation[: len(tau)])
    d = actuator.delay
    felt = np.empty_like(tau)
    felt[:d] = actuator.hold
    felt[d:] = tau[: len(tau) - d]
    return felt


class Measurement:
    """q as the controllers measure it (method §2, beyond the paper): the true q plus seeded
    Gaussian noise, then rounded to the encoder's resolution 2π/(counts·|G_i|) at the joint.
    The noise of every control instant is drawn once, before the run, from
    `SeedSequence(seed)`: the runs of one scenario (same seed) see the same noise. Only the
    controllers' input changes; the divergence check and the log keep the true q."""

    def __init__(self, config: MeasurementConfig, *, steps: int, seed: int):
        # as the compiled step takes them: no noise = no rows, no encoder = a resolution of 0
        self.noise = np.zeros((0, NUM_JOINTS))  # (steps, n) [rad]
        if config.noise_std > 0.0:
            rng = np.random.default_rng(np.random.SeedSequence(seed))
            self.noise = rng.normal(0.0, config.noise_std, size=(steps, NUM_JOINTS))
        self.resolution = np.zeros(NUM_JOINTS)  # (n,) [rad]
        if config.quantization == "encoder":
            self.resolution = 2.0 * np.pi / (config.encoder_counts * np.abs(np.array(GEAR_RATIO)))

    @property
    def is_exact(self) -> bool:
        return len(self.noise) == 0 and not self.resolution.any()

    def __call__(self, k: int, q: np.ndarray) -> np.ndarray:
        """q as measured at step k: the compiled step's own function (`compiled.measure`)."""
        return measure(np.ascontiguousarray(q, dtype=float), k, self.noise, self.resolution)


@dataclass
class RunOutcome:
    log: RunLog
    wall_time: float  # s, simulation + recording + λ (not the log write)
    status: str  # "ok", "diverged" or "error" (the controller raised)
    message: str
    simulation_time: float = float("nan")  # s, Simulator.Initialize + AdvanceTo only
    lambda_time: float = 0.0  # s, the true λ after the run
    # (steps, n) N·m, with a drive only (`Actuator`): the plant's actuation input read at each
    # control instant t_k before that instant's updates — a delay's output is then what acted
    # over [t_{k−1}, t_k), a lag's is its state at t_k; NaN after the last step taken
    actuation: np.ndarray | None = None


@dataclass(frozen=True)
class RunSetup:
    """A run's set-up from the parameters, before its controller is built: the same for both
    engines (`run_setup`)."""

    sim: SimulationConfig
    condition: UncertaintyConfig
    reference: Reference
    steps: int  # control instants t_k = k·Ts, k = 0 … steps − 1
    q0: np.ndarray  # (n,) rad, the reference's initial position: the arm starts there at rest
    nominal: CompiledDynamics  # the controller's own model, never the true plant
    forces: JointForces
    variation: PlantVariation
    actuator: Actuator
    measurement: Measurement

    @property
    def duration(self) -> float:
        return self.sim.duration

    @property
    def control_period(self) -> float:
        return self.sim.control_period


def run_setup(params: Params, condition_name: str) -> RunSetup:
    """The set-up of a run of `params` in condition `condition_name` (either engine)."""
    sim = params.simulation
    condition = params.conditions.get(condition_name)
    reference = Reference(params.reference)
    steps = math.floor(sim.duration / sim.control_period + 1e-9)
    nominal = compiled_model()
    q0 = reference.initial_position()
    return RunSetup(sim=sim, condition=condition, reference=reference, steps=steps, q0=q0,
                    nominal=nominal, forces=JointForces(condition),
                    variation=plant_variation(condition), actuator=Actuator.of(sim, q0, nominal),
                    measurement=Measurement(sim.measurement, steps=steps, seed=sim.seed))


def describe_failure(run: RunBuffers, k: int) -> str:
    """Why recorded step k of a run is out of bounds (the divergence test of `within_bounds`)."""
    t = run.times[k]
    row = run.record[k]
    q, tau, q_d = row[POSITION], row[TORQUE], run.reference[0, k]
    if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(q))):
        return f"non-finite state or torque at t = {t:.3f} s"
    error = np.abs(q - q_d)
    if error.max() > run.max_joint_error:
        j = int(error.argmax())
        return (
            f"joint error |q−q_d| of j{j + 1} = {error[j]:.6g} rad exceeds "
            f"{run.max_joint_error:g} rad at t = {t:.3f} s"
        )
    peak = np.abs(tau)
    j = int(peak.argmax())
    return (
        f"torque |τ| of j{j + 1} = {peak[j]:.6g} N·m exceeds {run.max_torque:g} N·m "
        f"at t = {t:.3f} s"
    )


def run_log(run: RunBuffers, n: int, *, certain: bool,
            uncertainty: Callable[[], TrueUncertainty] | None, has_observer: bool,
            metadata: dict, actuation: np.ndarray | None = None,
            reference_position: np.ndarray | None = None) -> tuple[RunLog, float]:
    """The `RunLog` of a run's first n recorded steps (Drake's and the compiled twin's), and
    the time [s] its true λ took. λ ≡ 0 when `certain` (the true plant is the nominal model,
    fed the computed torque); otherwise `uncertainty()` gives the `TrueUncertainty` to evaluate
    on the samples, or λ is unknown (NaN) when it is None. `actuation`: the torque the plant
    felt at the samples (`felt_torque`; None: the logged τ). The log's τ is the computed one.
    `reference_position`: p_d of the n reference samples, if the caller has it already."""
    record = run.record[:n]
    t = run.times[:n].copy()
    q, qdot = record[:, POSITION].copy(), record[:, VELOCITY].copy()
    tau = record[:, TORQUE].copy()
    ref_q, ref_v = run.reference[0, :n].copy(), run.reference[1, :n].copy()
    lambda_start = time.perf_counter()
    if certain:
        lambda_true = np.zeros_like(q)
    elif uncertainty is None:
        lambda_true = np.full_like(q, np.nan)
    else:
        lambda_true = uncertainty()(t, q, qdot, tau, actuation)
    lambda_time = time.perf_counter() - lambda_start
    log = RunLog(
        t=t,
        q=q,
        q_d=ref_q,
        qdot=qdot,
        qdot_d=ref_v,
        tau=tau,
        sliding=record[:, SLIDING].copy(),
        velocity_estimate=record[:, VELOCITY_ESTIMATE].copy(),
        lambda_true=lambda_true,
        p=output_position(q),
        p_d=output_position(ref_q) if reference_position is None else reference_position.copy(),
        z1=record[:, RECORD_Z1].copy() if has_observer else None,
        z2=record[:, RECORD_Z2].copy() if has_observer else None,
        z3=record[:, RECORD_Z3].copy() if has_observer else None,
        metadata=metadata,
    )
    return log, lambda_time

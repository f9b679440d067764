"""The small interfaces every part of stsmc depends on, with no Drake import.

Controllers get their nominal model through `DynamicsModel`, so they can be unit-tested on
hand-built 1-DOF/2-DOF models; the simulation gives them the Drake PUMA 560. Everything that
is logged per control step travels as a `RunLog`, which is what metrics and reports read.

Sign conventions (method §1): M(q) q̈ + C(q, q̇) q̇ + g(q) = τ, so `coriolis` is C(q, v)·v
(Drake's CalcBiasTerm) and `gravity` is g(q) = −(Drake's CalcGravityGeneralizedForces).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

import numpy as np

JOINT_NAMES = ("j1", "j2", "j3", "j4", "j5", "j6")
# The paper's three controllers (its claims and tables are about these); every registered
# controller, these, the baselines and plugins: `stsmc.pipeline.control.registry`.
PAPER_CONTROLLER_NAMES = ("tsmc", "esmc", "hostsmc")
BASELINE_CONTROLLER_NAMES = ("computed_torque", "boundary_layer")  # method §11
BUILTIN_CONTROLLER_NAMES = (*PAPER_CONTROLLER_NAMES, *BASELINE_CONTROLLER_NAMES)
CONTROLLER_NAMES = PAPER_CONTROLLER_NAMES
CONDITION_NAMES = ("certain", "uncertain")


class DynamicsTerms(NamedTuple):
    mass_matrix: np.ndarray  # M(q), (n, n) [kg·m²]
    coriolis: np.ndarray  # C(q, v)·v, (n,) [N·m]
    gravity: np.ndarray  # g(q), (n,) [N·m]


class DynamicsModel(Protocol):
    """A rigid-body model M(q), C(q, v)·v, g(q) of an n-joint arm."""

    num_joints: int

    def terms(self, q: np.ndarray, v: np.ndarray) -> DynamicsTerms:
        """All three terms at (q, v) in one call (one context update)."""
        ...

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ = M⁻¹(q)(τ − C(q, v)v − g(q)) [rad/s²]."""
        ...


class ReferenceSample(NamedTuple):
    q: np.ndarray  # q_d [rad]
    v: np.ndarray  # q̇_d [rad/s]
    a: np.ndarray  # q̈_d [rad/s²]


@dataclass
class ControlStep:
    """What a controller returns at one control instant t_k (all arrays shape (n,))."""

    tau: np.ndarray  # torque for [t_k, t_k + Ts) [N·m] (a drive may delay and lag it: run.Actuator)
    # S = α e + (x̂₂ − q̇_d) [rad/s]; a controller without a sliding variable may give None
    # (logged as NaN: no reaching time) or its own error variable
    sliding: np.ndarray | None
    velocity_estimate: np.ndarray | None  # x̂₂ used in S and U_eq [rad/s]; None: NaN in the log
    # Observer states at t_k (before this step's Euler update); None for controllers without one.
    z1: np.ndarray | None = None  # position estimate [rad]
    z2: np.ndarray | None = None  # velocity estimate [rad/s]
    z3: np.ndarray | None = None  # lumped-uncertainty estimate λ̂ [rad/s²]


@dataclass
class RunBuffers:
    """What a run preallocates for its N control instants and hands to a compiled controller
    (`compiled_step`), which writes step k into row k."""

    times: np.ndarray  # (N,) t_k [s]
    record: np.ndarray  # (N, 8, n): q, q̇ (true), τ, S, x̂₂, ẑ₁, ẑ₂, ẑ₃ (channels of controllers.compiled)
    reference: np.ndarray  # (3, N, n): q_d, q̇_d, q̈_d at t_k
    noise: np.ndarray  # (N, n) measurement noise on q [rad], or (0, n) for none
    resolution: np.ndarray  # (n,) encoder resolution [rad], zeros for none
    max_joint_error: float  # |q − q_d| beyond this is a diverged run [rad]
    max_torque: float  # |τ| beyond this is a diverged run [N·m]


class Controller(Protocol):
    """A discrete-time controller, stepped once per control period Ts: the built-ins and any
    plugin (`stsmc.pipeline.control.registry`). Optional attributes a run reads if present:
    `has_observer` (bool: log ẑ₁ … ẑ₃ from `ControlStep`) and `compiled_step(run)` (the built-ins'
    compiled per-step kernel, `CompiledController`)."""

    name: str

    def reset(self, q0: np.ndarray) -> None:
        """Start from rest at measured position q0 (internal states re-initialised)."""
        ...

    def step(self, t: float, q: np.ndarray, ref: ReferenceSample) -> ControlStep:
        """Torque for [t, t + Ts) from the measured q(t) and the reference at t; then advance
        internal states (observer, super-twisting integral, last position) by one Ts."""
        ...


class CompiledController(Controller, Protocol):
    """A controller that can also run a whole step compiled (the built-in three on the
    compiled PUMA model): `compiled_step(run)` returns `step(k, t, x) -> bool` that measures,
    steps, records row k of `run` and returns False on divergence, or None when it cannot."""

    def compiled_step(self, run: RunBuffers) -> Any: ...


@dataclass
class RunLog:
    """Every control step of one run (one controller × one condition); N samples at t_k = k·Ts.

    Arrays are float64; per-joint arrays are (N, 6), positions p/p_d are (N, 3)."""

    t: np.ndarray  # (N,) [s]
    q: np.ndarray  # measured joint position [rad]
    q_d: np.ndarray  # reference position [rad]
    qdot: np.ndarray  # true joint velocity [rad/s]
    qdot_d: np.ndarray  # reference velocity [rad/s]
    tau: np.ndarray  # the torque the controller computed and held [N·m] (what the plant felt unless
    # simulation.computation_delay / actuator_lag delay and lag it: run.Actuator)
    sliding: np.ndarray  # S [rad/s]
    velocity_estimate: np.ndarray  # x̂₂ [rad/s]
    lambda_true: np.ndarray  # true lumped uncertainty λ [rad/s²] (zeros when certain)
    p: np.ndarray  # output position: the paper's FK (eq. 32–34) at q in its joint convention [m]
    p_d: np.ndarray  # same at q_d [m]
    z1: np.ndarray | None = None  # observer states, None for TSMC
    z2: np.ndarray | None = None
    z3: np.ndarray | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    # metadata keys: controller, condition, params (the resolved parameter dict), gains
    # (resolved per-controller gains), package_version, git_revision, params_hash,
    # status ("ok", "diverged", or "error": a plugin controller raised), message (why it
    # stopped early, or "")

    @property
    def control_period(self) -> float:
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else float("nan")

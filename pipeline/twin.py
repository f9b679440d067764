"""A compiled twin of one Drake run (SPEC §12): the same closed loop as `simulate.simulate_run`,
stepped by one numba kernel instead of Drake's Simulator, returning the same `RunOutcome`.

What is the same, and where it comes from:
- the true plant: `simulate.compiled_model(variation)`, the `KinematicTree` read off the Drake
  plant the run's diagram parses (payload, link-mass scale, reflected rotor inertia Jm·G²,
  gravity), no second copy of any parameter; its forward dynamics by `models/forward_dynamics.py`;
- friction, exactly Drake's `DoorHinge` torque law with the config `simulate.JointForces` gives
  it (multibody/tree/door_hinge.cc, `CalcHingeFrictionalTorque`, no spring, no catch, no static
  friction): −(F_c tanh(q̇/v_s) + B q̇); the disturbance, exactly Drake's time-based `Sine` with
  amplitude −A: −A sin(ω t + φ) on the applied generalized force;
- the controller: the run's own controller object and its compiled step
  (`controllers.compiled.control_step`: measurement noise and encoder, law, torque limit,
  observer, record row, divergence test), called at every control instant t_k with the state
  there, its τ_k held over [t_k, t_{k+1}) (zero-order hold);
- the integrator: Drake's fixed-step RK3 (`RungeKutta3Integrator::DoStep`, Kutta's third-order
  tableau c = (0, ½, 1), a₂₁ = ½, a₃₁ = −1, a₃₂ = 2, b = (⅙, ⅔, ⅙)), written in its
  floating-point order, and the step boundaries of `IntegratorBase::IntegrateNoFurtherThanTime`
  under `Simulator::AdvanceTo`: steps of max_step, except that a step reaching within
  1.01·max_step of the next control instant is stretched (or shrunk) to end exactly on it; the
  control instants by `LeafSystem`'s `GetNextSampleTime` (ceil(t/Ts)·Ts);
- the log: the same `RunLog` arrays (`simulate.run_log`), so `metrics.run_metrics` scores both
  with the same code; the true λ, when asked, by the same `simulate.TrueUncertainty`.

What differs: Drake's plant solves its dynamics by the articulated-body algorithm, the twin by a
composite-rigid-body M and a Cholesky solve: the same equations in another order of round-off.
A switching law amplifies that last bit where S crosses 0, so trajectories agree to round-off
(measured ≤ 2e-10 rad over 10 s) until the first sample where sgn S differs, and only
statistically after it; tests/test_twin.py measures both, and the whole-run metrics stay within
results/tolerances.yaml.

One path is not replicated: Drake's integrator raising (a "diverged: integration failed"
outcome), which fixed-step RK3 does not do; in the twin a blown-up state turns NaN and the next
control step reports it as a non-finite state.

Speed (benchmarks/bench_engine.py): ≈ 10 µs a 1 ms step on a loaded 2-core machine, 0.11–0.17×
Drake's floor there (the plant alone at constant torque).

What the twin refuses (`TwinUnsupported`, a `ParamsError`, so a caller can fall back to Drake):
a controller without the built-in compiled step (a plugin), an integrator other than fixed-step
`runge_kutta3` (`simulation.error_control: true` or another scheme).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from numba import njit

from stsmc.models.forward_dynamics import ForwardDynamicsWork, forward_dynamics_into
from stsmc.models.kernel_cache import use_source_keyed_cache
from stsmc.models.rigid_body import unpack_tree
from stsmc.pipeline.config import Params, ParamsError
from stsmc.pipeline.controllers.compiled import RECORD_CHANNELS, TORQUE, control_step
from stsmc.pipeline.interfaces import RunBuffers
from stsmc.pipeline.reference import Reference
from stsmc.pipeline.simulate import (
    NUM_JOINTS,
    JointForces,
    Measurement,
    RunOutcome,
    TrueUncertainty,
    compiled_model,
    describe_failure,
    plant_variation,
    run_log,
)

use_source_keyed_cache()  # before any @njit(cache=True) below (models/kernel_cache.py)

# Drake's `IntegratorBase::get_stretch_factor()`: a step that would end within this many
# max_steps of the next event ends on the event instead.
STRETCH_FACTOR = 1.01
# rows of the `forces` array the kernels take (n values each)
VISCOUS, COULOMB, SMOOTHING, NEGATIVE_AMPLITUDE, OMEGA, PHASE = range(6)
FORCE_ROWS = 6


class TwinUnsupported(ParamsError):
    """The twin cannot run this (controller, settings): run it on Drake (`simulate_run`)."""


# --- compiled kernels ----------------------------------------------------------------------


@njit(cache=True)
def next_sample_time(t, period):
    """The first control instant after t: Drake's `GetNextSampleTime` for offset 0."""
    next_k = math.ceil(t / period)
    next_t = next_k * period
    if next_t <= t:
        next_t = (next_k + 1) * period
    return next_t


@njit(cache=True, inline="always")
def plant_derivative_into(t, x, tau, plant, forces, has_friction, has_disturbance, work,
                          generalized_force, derivative):
    """ẋ = (q̇, q̈) of the true plant at (t, x) under the held actuation τ:
    M q̈ = τ − A sin(ω t + φ) − (F_c tanh(q̇/v_s) + B q̇) − C q̇ − g. `plant`: the true tree's
    arrays (`KinematicTree.arrays` order); `work`: `ForwardDynamicsWork.arrays()`."""
    n = tau.shape[0]
    q, v = x[:n], x[n:]
    for i in range(n):
        f = tau[i]
        if has_disturbance:  # Drake's Sine(−A, ω, φ): (−A)·sin(ω t + φ)
            f += forces[NEGATIVE_AMPLITUDE, i] * np.sin(forces[OMEGA, i] * t + forces[PHASE, i])
        if has_friction:  # DoorHinge: −(F_c·s + F_static·doublet + B·q̇), F_static = 0
            s = np.tanh(v[i] / forces[SMOOTHING, i])
            f += -(forces[COULOMB, i] * s + forces[VISCOUS, i] * v[i])
        generalized_force[i] = f
        derivative[i] = v[i]  # q̇ = v for revolute joints
    (joint_rotation, joint_position, axis, mass, center_of_mass, inertia, rotor_inertia,
     gravity) = plant
    (body_moment, body_inertia, rotation, force, torque, zero, bias, mass_matrix, composite_mass,
     composite_moment, composite_inertia, scratch) = work
    forward_dynamics_into(joint_rotation, joint_position, axis, mass, center_of_mass, inertia,
                          rotor_inertia, gravity, q, v, generalized_force, body_moment,
                          body_inertia, rotation, force, torque, zero, bias, mass_matrix,
                          composite_mass, composite_moment, composite_inertia, scratch,
                          derivative[n:])


@njit(cache=True)
def rk3_step(t0, h, x, tau, plant, forces, has_friction, has_disturbance, work, stages):
    """One step of Drake's `RungeKutta3Integrator::DoStep` in place on x, in its order:
    x_a = x₀ + (h/2)ẋ₀ at t₀ + h/2; x_b = (x₀ + (−h)ẋ₀) + (2h)ẋ_a at t₀ + h;
    x₁ = ((x₀ + (h/6)ẋ₀) + (4·h/6)ẋ_a) + (h/6)ẋ_b."""
    x0, xs, d0, da, db, generalized_force = stages
    plant_derivative_into(t0, x, tau, plant, forces, has_friction, has_disturbance, work,
                          generalized_force, d0)
    half = h / 2
    for i in range(x.shape[0]):
        x0[i] = x[i]
        xs[i] = x[i] + half * d0[i]
    plant_derivative_into(t0 + half, xs, tau, plant, forces, has_friction, has_disturbance,
                          work, generalized_force, da)
    twice = 2 * h
    for i in range(x.shape[0]):
        xs[i] = x0[i] + (-h) * d0[i]
        xs[i] = xs[i] + twice * da[i]
    plant_derivative_into(t0 + h, xs, tau, plant, forces, has_friction, has_disturbance,
                          work, generalized_force, db)
    h6 = h / 6.0
    four_h6 = 4 * h6
    for i in range(x.shape[0]):
        x[i] = x0[i] + h6 * d0[i]
        x[i] = x[i] + four_h6 * da[i]
        x[i] = x[i] + h6 * db[i]


@njit(cache=True)
def integrate_to_next_sample(t, x, tau, control_period, max_step, plant, forces,
                             has_friction, has_disturbance, work, stages):
    """Integrate x from control instant t to the next one with τ held, in Drake's fixed steps
    (`IntegrateNoFurtherThanTime`: max_step unless the next event is within 1.01·max_step, then
    the step ends on it); returns the time reached (exactly the next instant)."""
    while True:
        event = next_sample_time(t, control_period)
        target = event
        if t + max_step * STRETCH_FACTOR < event:
            target = t + max_step
        rk3_step(t, target - t, x, tau, plant, forces, has_friction, has_disturbance, work,
                 stages)
        t = target  # Drake sets the context's time to the target, not t + h
        if target == event:
            return t


@njit(cache=True)
def closed_loop(first, last, t, x, kind, gains, state, nominal_tree, times, record, reference,
                noise, resolution, max_joint_error, max_torque, control_period, max_step,
                plant_tree, forces, has_friction, has_disturbance, work, stages):
    """Control steps first … last−1 from the state x at time t (the instant of step `first`):
    at each, the controller's compiled step, then the plant to the next instant under its τ.
    Returns (steps taken so far, time reached, ok); ok is False when step k diverged, which
    stops the run there with k + 1 recorded steps, as the Drake adapter's termination does.
    `plant_tree` is packed (`KinematicTree.packed`); the kernels below take it unpacked, once
    here rather than at every derivative (≈ 0.5 µs each)."""
    plant = unpack_tree(plant_tree, x.shape[0] // 2)
    for k in range(first, last):
        if not control_step(kind, k, x, times, t, record, reference, noise, resolution, gains,
                            state, nominal_tree, max_joint_error, max_torque):
            return k + 1, t, False
        t = integrate_to_next_sample(t, x, record[k, TORQUE], control_period, max_step,
                                     plant, forces, has_friction, has_disturbance, work,
                                     stages)
    return last, t, True


# --- the run -------------------------------------------------------------------------------


def check_supported(params: Params) -> None:
    """Raise `TwinUnsupported` unless the run's integrator is the one the twin replicates."""
    sim = params.simulation
    if sim.integrator != "runge_kutta3" or sim.error_control:
        raise TwinUnsupported(
            f"{params.source}: the compiled twin replicates fixed-step runge_kutta3 only "
            f"(simulation.integrator {sim.integrator!r}, error_control {sim.error_control}): "
            "run it on Drake (simulate_run)")


def compiled_controller_parts(controller, name: str):
    """(kind, gains, state, packed nominal tree) of a controller the twin can step, or
    `TwinUnsupported`: only the built-in compiled step, unchanged, on the compiled model."""
    from stsmc.pipeline.controllers.base import SlidingModeController

    packed_tree = getattr(getattr(controller, "model", None), "packed_tree", None)
    if (not isinstance(controller, SlidingModeController)
            or type(controller).compiled_step is not SlidingModeController.compiled_step
            or type(controller).step is not SlidingModeController.step
            or packed_tree is None):
        raise TwinUnsupported(
            f"controller {name!r} has no built-in compiled step: the compiled twin cannot run "
            "it; run it on Drake (simulate_run)")
    controller._check_ready()
    return controller.kind, controller.gains, controller.state, packed_tree


def plant_forces(forces: JointForces) -> np.ndarray:
    """The condition's friction and disturbance numbers as the kernels' `forces` rows."""
    rows = np.zeros((FORCE_ROWS, NUM_JOINTS))
    rows[VISCOUS], rows[COULOMB] = forces.viscous, forces.coulomb
    rows[SMOOTHING] = forces.smoothing
    rows[NEGATIVE_AMPLITUDE] = -forces.amplitude  # the Sine source's amplitude (simulate.py)
    rows[OMEGA], rows[PHASE] = forces.omega, forces.phase
    return rows


def simulate_run_twin(
    *,
    params: Params,
    controller_name: str,
    condition_name: str,
    gains: dict,
    metadata: dict | None = None,
    progress: Callable[[float], None] | None = None,
    true_uncertainty: bool = False,
) -> RunOutcome:
    """`simulate.simulate_run` on the compiled twin: the same arguments, the same `RunOutcome`
    (status "ok" or "diverged", the same log arrays and metadata). `simulation_time` is the
    kernel's time. Raises `TwinUnsupported` (a ParamsError) for what only Drake runs — a
    plugin controller or a controller without the built-in compiled step, an integrator
    other than fixed-step RK3 — so a caller falls back to `simulate_run`.

    `true_uncertainty` defaults to False (studies do without λ); True computes λ exactly as
    `simulate_run` does (`TrueUncertainty`, from the logged samples)."""
    from stsmc.pipeline.controllers import make_controller
    from stsmc.pipeline.controllers.registry import is_plugin

    start = time.perf_counter()
    check_supported(params)
    if is_plugin(controller_name):
        raise TwinUnsupported(
            f"controller {controller_name!r} is a plugin: the compiled twin runs only the "
            "built-in compiled steps; run it on Drake (simulate_run)")
    sim = params.simulation
    duration, Ts = sim.duration, sim.control_period
    steps = math.floor(duration / Ts + 1e-9)
    condition = params.conditions.get(condition_name)
    reference = Reference(params.reference)
    nominal = compiled_model()
    forces = JointForces(condition)
    variation = plant_variation(condition)
    q0 = reference.initial_position()
    controller = make_controller(controller_name, nominal, gains,
                                 torque_limit=params.controllers.torque_limit)
    controller.reset(q0)
    kind, controller_gains, controller_state, nominal_tree = compiled_controller_parts(
        controller, controller_name)
    plant = nominal if condition.is_nominal else compiled_model(variation)

    measurement = Measurement(sim.measurement, steps=steps, seed=sim.seed)
    samples = reference(np.arange(steps) * Ts)  # as the Drake adapter computes them
    run = RunBuffers(
        times=np.zeros(steps),
        record=np.full((steps, RECORD_CHANNELS, NUM_JOINTS), np.nan),
        reference=np.ascontiguousarray(np.stack([samples.q, samples.v, samples.a])),
        noise=measurement.noise,
        resolution=measurement.resolution,
        max_joint_error=float(sim.divergence.max_joint_error),
        max_torque=float(sim.divergence.max_torque),
    )
    x = np.concatenate([q0, np.zeros(NUM_JOINTS)])
    has_friction = bool(forces.viscous.any() or forces.coulomb.any())  # DoorHinges in Drake
    has_disturbance = bool(forces.amplitude.any())  # a Sine source in Drake
    work = ForwardDynamicsWork(plant.tree).arrays()
    stages = tuple(np.empty(2 * NUM_JOINTS) for _ in range(5)) + (np.empty(NUM_JOINTS),)
    kernel_arguments = (
        kind, controller_gains, controller_state, nominal_tree, run.times, run.record,
        run.reference, run.noise, run.resolution, run.max_joint_error, run.max_torque,
        float(Ts), float(sim.max_step), plant.packed_tree, plant_forces(forces), has_friction,
        has_disturbance, work, stages)

    simulation_start = time.perf_counter()
    # in chunks of 0.5 s only to report progress, as simulate_run does: the kernel's loop
    # restarts on the same state and instant, so chunking does not change a bit
    chunk_steps = max(1, round(0.5 / Ts))
    count, t, ok = 0, 0.0, True
    while ok and count < steps:
        count, t, ok = closed_loop(count, min(steps, count + chunk_steps), t, x,
                                   *kernel_arguments)
        if progress is not None:
            progress(count / steps)
    simulation_time = time.perf_counter() - simulation_start
    status, message = "ok", ""
    if not ok:
        status, message = "diverged", describe_failure(run, count - 1)

    log, lambda_time = run_log(
        run, count, certain=condition.is_nominal,
        uncertainty=(lambda: TrueUncertainty(nominal, plant, forces)) if true_uncertainty else None,
        has_observer=bool(controller.has_observer),
        metadata={**(metadata or {}), "controller": controller_name, "condition": condition_name,
                  "duration_s": duration, "status": status, "message": message})
    return RunOutcome(log=log, wall_time=time.perf_counter() - start, status=status,
                      message=message, simulation_time=simulation_time, lambda_time=lambda_time)

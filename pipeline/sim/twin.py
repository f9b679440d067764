"""A compiled twin of one Drake run (method §12): the same closed loop as `drake.simulate_run`,
stepped by one numba kernel (`twin_kernels.py`) instead of Drake's Simulator, returning the same
`RunOutcome`.

The same plant (read off the same parsed Drake plant), friction law and disturbance, the same
compiled control step and drive, Drake's fixed-step RK3 in its floating-point order with its
step boundaries, and the same log arrays. What differs is the order of round-off of the forward
dynamics: over runs of a few seconds q agrees to round-off and every metric is within
results/tolerances.yaml (tests/test_twin.py); over longer runs a sliding-mode loop is chaotic,
and every study's Drake check judges separated runs against twin′ runs (`perturbation`). A run
the twin cannot take (a plugin, another integrator) raises `TwinUnsupported`. The design in
full: docs/design/twin.md.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from stsmc.models.forward_dynamics import ForwardDynamicsWork
from stsmc.models.puma560 import output_position
from stsmc.pipeline.config import Params, ParamsError
from stsmc.pipeline.control.compiled import POSITION, RECORD_CHANNELS, TORQUE, control_work
from stsmc.pipeline.control.reference import Reference
from stsmc.pipeline.interfaces import RunBuffers
from stsmc.pipeline.runtime.recent import Recent
from stsmc.pipeline.sim.run import (
    NUM_JOINTS,
    JointForces,
    RunOutcome,
    TrueUncertainty,
    compiled_model,
    describe_failure,
    felt_torque,
    run_log,
    run_setup,
)
from stsmc.pipeline.sim.twin_kernels import (
    COULOMB,
    FORCE_ROWS,
    NEGATIVE_AMPLITUDE,
    OMEGA,
    PHASE,
    SMOOTHING,
    VISCOUS,
    closed_loop,
)


class TwinUnsupported(ParamsError):
    """The twin cannot run this (controller, settings): run it on Drake (`simulate_run`)."""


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
    from stsmc.pipeline.control.base import SlidingModeController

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


# A test-only hook: a twin whose friction is this factor off (e.g. "1.05"), in every process
# that inherits the environment, so that a test can show the Drake check catching a wrong twin
# (tests/test_drake_check.py). Unset, the twin's friction is the condition's.
WRONG_FRICTION_ENV = "STSMC_TEST_TWIN_FRICTION_SCALE"


def plant_forces(forces: JointForces) -> np.ndarray:
    """The condition's friction and disturbance numbers as the kernels' `forces` rows (the
    friction scaled by WRONG_FRICTION_ENV's factor when a test sets it)."""
    import os

    scale = float(os.environ.get(WRONG_FRICTION_ENV) or 1.0)
    rows = np.zeros((FORCE_ROWS, NUM_JOINTS))
    rows[VISCOUS], rows[COULOMB] = forces.viscous * scale, forces.coulomb * scale
    rows[SMOOTHING] = forces.smoothing
    rows[NEGATIVE_AMPLITUDE] = -forces.amplitude  # the Sine source's amplitude (sim/drake.py)
    rows[OMEGA], rows[PHASE] = forces.omega, forces.phase
    return rows


REFERENCE_CACHE_SIZE = 8  # the last few setups' reference along the run, per process
_reference_cache: Recent[tuple[np.ndarray, np.ndarray]] = Recent(REFERENCE_CACHE_SIZE)


def reference_along_run(config: Any, steps: int, period: float) -> tuple[np.ndarray, np.ndarray]:
    """(q_d, q̇_d, q̈_d stacked (3, steps, n), the output position p_d of q_d (steps, 3) [m]) at
    the run's control instants k·Ts, as the Drake adapter computes them; computed once per
    process for the same reference and instants (every trial of a tune setup runs on them:
    ≈ 2 ms a run otherwise). `config`: the `reference` section. Read-only: a run takes a copy."""

    def compute() -> tuple[np.ndarray, np.ndarray]:
        samples = Reference(config)(np.arange(steps) * period)
        stacked = np.ascontiguousarray(np.stack([samples.q, samples.v, samples.a]))
        position = output_position(stacked[0].copy())  # as run_log computes it from q_d
        for array in (stacked, position):
            array.setflags(write=False)
        return stacked, position

    return _reference_cache.get((repr(config), steps, period), compute)


def simulate_run_twin(
    *,
    params: Params,
    controller_name: str,
    condition_name: str,
    gains: dict,
    metadata: dict | None = None,
    progress: Callable[[float], None] | None = None,
    true_uncertainty: bool = False,
    perturbation: float = 0.0,
    perturbation_seed: int = 0,
    error_bound: Any = None,
) -> RunOutcome:
    """`drake.simulate_run` on the compiled twin: the same arguments, the same `RunOutcome`
    (status "ok" or "diverged", the same log arrays and metadata). `simulation_time` is the
    kernel's time. Raises `TwinUnsupported` (a ParamsError) for what only Drake runs — a
    plugin controller or a controller without the built-in compiled step, an integrator
    other than fixed-step RK3 — so a caller falls back to `simulate_run`.

    `true_uncertainty` defaults to False (studies do without λ); True computes λ exactly as
    `simulate_run` does (`TrueUncertainty`, from the logged samples).

    `perturbation` ε ≠ 0 makes it a twin′ run (a Drake check's chaos floor,
    `studies/drake_check/`): after every RK3 step each state component x_i becomes
    x_i + x_i·ε·u_i, u_i in [−1, 1) drawn from (`perturbation_seed`, the step, i) by a
    counter-based generator (`twin_kernels.perturb_state`); ε = 2⁻⁵² is a change of about one ulp.
    ε = 0 (the default) runs bit for bit as without it.

    `error_bound` (`studies.early.RunBound`, an inference's early rejection): after every chunk
    its `exceeded(Σ e_p², Σ e_p, N)` over the samples so far is asked, and a run it says cannot
    be accepted any more ends there with status "stopped" (its bounds in `error_bound.bounds`)."""
    from stsmc.pipeline.control import make_controller
    from stsmc.pipeline.control.registry import is_plugin

    start = time.perf_counter()
    check_supported(params)
    if is_plugin(controller_name):
        raise TwinUnsupported(
            f"controller {controller_name!r} is a plugin: the compiled twin runs only the "
            "built-in compiled steps; run it on Drake (simulate_run)")
    setup = run_setup(params, condition_name)
    sim, duration, Ts, steps = setup.sim, setup.duration, setup.control_period, setup.steps
    condition, q0, nominal, forces = setup.condition, setup.q0, setup.nominal, setup.forces
    controller = make_controller(controller_name, nominal, gains,
                                 torque_limit=params.controllers.torque_limit)
    controller.reset(q0)
    kind, controller_gains, controller_state, nominal_tree = compiled_controller_parts(
        controller, controller_name)
    plant = nominal if condition.is_nominal else compiled_model(setup.variation)
    actuator, measurement = setup.actuator, setup.measurement
    reference_samples, reference_position = reference_along_run(params.reference, steps, Ts)
    run = RunBuffers(
        times=np.zeros(steps),
        record=np.full((steps, RECORD_CHANNELS, NUM_JOINTS), np.nan),
        reference=reference_samples.copy(),  # writable: a read-only array is another kernel type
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
    lagged = actuator.hold.copy()  # the lag's state, from the hold torque (as in Drake)
    lag_stages = tuple(np.empty(NUM_JOINTS) for _ in range(5))
    actuation = np.full((steps if actuator.present else 0, NUM_JOINTS), np.nan)
    kernel_arguments = (
        kind, controller_gains, controller_state, nominal_tree, run.times, run.record,
        run.reference, run.noise, run.resolution, run.max_joint_error, run.max_torque,
        float(Ts), float(sim.max_step), plant.packed_tree, plant_forces(forces), has_friction,
        has_disturbance, work, stages, actuator.delay, actuator.hold, actuator.lag, lagged,
        lag_stages, actuation, control_work(NUM_JOINTS), float(perturbation),
        int(perturbation_seed))

    simulation_start = time.perf_counter()
    # in chunks of 0.5 s only to report progress, as simulate_run does: the kernel's loop
    # restarts on the same state and instant, so chunking does not change a bit
    chunk_steps = max(1, round(0.5 / Ts))
    count, t, ok, stopped = 0, 0.0, True, False
    sum_square = sum_error = 0.0  # Σ e_p², Σ e_p over the samples so far (error_bound's)
    while ok and count < steps and not stopped:
        first = count
        count, t, ok = closed_loop(count, min(steps, count + chunk_steps), t, x,
                                   *kernel_arguments)
        if progress is not None:
            progress(count / steps)
        if error_bound is not None and ok and count < steps:
            error = np.linalg.norm(reference_position[first:count]
                                   - output_position(run.record[first:count, POSITION]), axis=1)
            sum_square += float(np.sum(np.square(error)))
            sum_error += float(np.sum(error))
            stopped = error_bound.exceeded(sum_square, sum_error, steps)
    simulation_time = time.perf_counter() - simulation_start
    status, message = "ok", ""
    if not ok:
        status, message = "diverged", describe_failure(run, count - 1)
    elif stopped:
        status, message = "stopped", f"stopped at t = {count * Ts:.6g} s: cannot be accepted"

    log, lambda_time = run_log(
        run, count, certain=condition.is_nominal and not actuator.present,
        uncertainty=(lambda: TrueUncertainty(nominal, plant, forces)) if true_uncertainty else None,
        has_observer=bool(controller.has_observer),
        metadata={**(metadata or {}), "controller": controller_name, "condition": condition_name,
                  "duration_s": duration, "status": status, "message": message},
        actuation=felt_torque(run.record[:count, TORQUE], actuation, actuator)
        if actuator.present else None,
        reference_position=reference_position if count == steps else None)
    return RunOutcome(log=log, wall_time=time.perf_counter() - start, status=status,
                      message=message, simulation_time=simulation_time, lambda_time=lambda_time,
                      actuation=actuation if actuator.present else None)

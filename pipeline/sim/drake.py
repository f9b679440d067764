"""Closed-loop simulation of one run (one controller × one condition) with Drake (method §3).

The diagram is: the true PUMA 560 `MultibodyPlant` (continuous, integrated by Drake's
Simulator) with the uncertain condition's joint friction as Drake `DoorHinge` force elements,
a `Sine` source for its disturbance (−τ_d(t) as a generalized force), and one adapter
`LeafSystem` that calls the controller from a periodic discrete update every Ts and holds its
torque (zero-order hold). The controller only sees the measured q and its own
nominal model; the adapter also records the true state and λ for the log.

Between the adapter and the plant's actuation input, a drive (`Actuator`, method §13; absent in
the paper's conditions) may add a computation delay of whole samples (Drake's
`DiscreteTimeDelay`) and a first-order lag (`FirstOrderLowPassFilter`, integrated with the
plant). The log's τ is always what the controller computed; the plant feels it delayed and
lagged, and the log's true λ is taken at the torque the plant felt.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import DiscreteTimeDelay, FirstOrderLowPassFilter, Sine

from stsmc.models.puma560 import JOINT_NAMES, PlantVariation, add_puma
from stsmc.pipeline.config import Params
from stsmc.pipeline.control.compiled import (
    POSITION,
    RECORD_CHANNELS,
    RECORD_Z1,
    RECORD_Z2,
    RECORD_Z3,
    SLIDING,
    TORQUE,
    VELOCITY,
    VELOCITY_ESTIMATE,
    within_bounds,
)
from stsmc.pipeline.control.reference import Reference
from stsmc.pipeline.interfaces import (
    Controller,
    ControlStep,
    ReferenceSample,
    RunBuffers,
    RunLog,
)
from stsmc.pipeline.sim.run import (
    NUM_JOINTS,
    Actuator,
    JointForces,
    Measurement,
    RunOutcome,
    TrueUncertainty,
    compiled_model,
    describe_failure,
    felt_torque,
    run_log,
    run_setup,
)

# EventStatus values are plain C++ values copied on return: made once, not once per step
_SUCCEEDED = EventStatus.Succeeded()
_DID_NOTHING = EventStatus.DidNothing()


def add_friction(plant: MultibodyPlant, forces: JointForces) -> None:
    """F(q̇) of `forces` as one `DoorHinge` per joint of a not-yet-finalized plant (none if
    F = 0): Drake's hinge friction, −k_df tanh(q̇/v_th) − b q̇ (with no static friction, spring
    or catch), which is `JointForces.friction` exactly, computed inside the plant. With τ_d as
    a `Sine` source (`disturbance_source`) both are C++, so the friction costs ≈ 0.02 s per
    10 s run where a `SymbolicVectorSystem` of the same expressions cost ≈ 0.1–0.2 s
    (benchmarks/bench_run.py)."""
    from pydrake.multibody.tree import DoorHinge, DoorHingeConfig

    if not (forces.viscous.any() or forces.coulomb.any()):
        return
    for i in range(NUM_JOINTS):
        config = DoorHingeConfig(
            spring_zero_angle_rad=0.0, spring_constant=0.0, static_friction_torque=0.0,
            catch_width=0.0, catch_torque=0.0,
            dynamic_friction_torque=float(forces.coulomb[i]),  # F_c [N·m]
            viscous_friction=float(forces.viscous[i]),  # B [N·m·s/rad]
            motion_threshold=float(forces.smoothing),  # v_s [rad/s]
        )
        plant.AddForceElement(DoorHinge(plant.GetJointByName(JOINT_NAMES[i]), config))


def disturbance_source(forces: JointForces):
    """−τ_d(t) of `forces` as a Drake `Sine` source (on the applied generalized force), or
    None when τ_d = 0."""
    if not forces.amplitude.any():
        return None
    return Sine(-forces.amplitude, forces.omega, forces.phase, True)  # time-based: t is the input


class DriveSystems:
    """An `Actuator`'s Drake systems between `source` (the held τ) and the plant's actuation
    input; with no delay and no lag, a plain connection (no system added)."""

    def __init__(self, builder: DiagramBuilder, actuator: Actuator, source, actuation) -> None:
        self.actuator = actuator
        self.delay = self.lag = None
        if actuator.delay > 0:
            self.delay = builder.AddSystem(
                DiscreteTimeDelay(actuator.control_period, actuator.delay - 1, NUM_JOINTS))
            builder.Connect(source, self.delay.get_input_port())
            source = self.delay.get_output_port()
        if actuator.lag > 0.0:
            self.lag = builder.AddSystem(FirstOrderLowPassFilter(actuator.lag, NUM_JOINTS))
            builder.Connect(source, self.lag.get_input_port())
            source = self.lag.get_output_port()
        builder.Connect(source, actuation)

    def initialize(self, context) -> None:
        """The drive's states at t = 0: every torque it holds is `hold` (the held source's own
        initial output, which the delay samples at t₀, is set by its owner)."""
        hold = self.actuator.hold
        if self.delay is not None:
            self.delay.GetMyMutableContextFromRoot(context).SetDiscreteState(
                np.tile(hold, self.actuator.delay))
        if self.lag is not None:
            self.lag.set_initial_output_value(self.lag.GetMyMutableContextFromRoot(context), hold)


def python_step(controller: Controller, run: RunBuffers, measurement: Measurement | None,
                errors: list[str] | None = None):
    """The per-step function for a controller with no compiled step (a plugin, or a built-in
    on a Python-only model): the same contract as `compiled_step`, in Python. A sliding
    variable or velocity estimate of None is logged as NaN. Whatever the controller raises
    stops the run: the message goes into `errors` and the step returns False (the run's status
    is then "error", not "diverged"); nothing is raised through Drake."""
    n = run.record.shape[2]
    reference, record, times = run.reference, run.record, run.times
    measure = None if measurement is None or measurement.is_exact else measurement
    name = getattr(controller, "name", type(controller).__name__)

    def step(k: int, t: float, x: np.ndarray) -> bool:
        q = x[:n]
        ref = ReferenceSample(reference[0, k], reference[1, k], reference[2, k])
        try:
            out: ControlStep = controller.step(t, q if measure is None else measure(k, q), ref)
            tau = np.ascontiguousarray(out.tau, dtype=float).reshape(n)
        except Exception as exc:  # a plugin's bug must not take the other runs with it
            if errors is None:
                raise
            errors.append(f"controller {name} raised at t = {t:.3f} s: "
                          f"{type(exc).__name__}: {exc}")
            times[k] = t
            record[k, POSITION], record[k, VELOCITY] = q, x[n:]
            return False
        times[k] = t
        row = record[k]
        row[POSITION], row[VELOCITY], row[TORQUE] = q, x[n:], tau
        if out.sliding is not None:
            row[SLIDING] = out.sliding
        if out.velocity_estimate is not None:
            row[VELOCITY_ESTIMATE] = out.velocity_estimate
        if out.z1 is not None:
            row[RECORD_Z1], row[RECORD_Z2], row[RECORD_Z3] = out.z1, out.z2, out.z3
        return bool(within_bounds(q, ref.q, tau, run.max_joint_error, run.max_torque))

    return step


class ControllerAdapter(LeafSystem):
    """Calls the controller from a periodic discrete update only, never from an output:
    Drake may evaluate outputs any number of times, but updates once per Ts. Each update is
    one call of the controller's step function (compiled for the built-in controllers), which
    writes the step into the run's buffers; the adapter holds τ_k (zero-order hold)."""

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
        self._control_period = control_period
        self._max_joint_error = max_joint_error
        self._max_torque = max_torque
        # q_d, q̇_d, q̈_d of every control instant, computed once (not per step)
        samples = reference(np.arange(steps) * control_period)
        self.run = RunBuffers(
            times=np.zeros(steps),
            record=np.full((steps, RECORD_CHANNELS, NUM_JOINTS), np.nan),
            reference=np.ascontiguousarray(np.stack([samples.q, samples.v, samples.a])),
            noise=np.zeros((0, NUM_JOINTS)) if measurement is None else measurement.noise,
            resolution=np.zeros(NUM_JOINTS) if measurement is None else measurement.resolution,
            max_joint_error=float(max_joint_error),
            max_torque=float(max_torque),
        )
        compiled = getattr(controller, "compiled_step", None)
        self._step = compiled(self.run) if compiled is not None else None
        self.compiled = self._step is not None
        self.errors: list[str] = []  # what the controller raised (python_step), at most one
        if self._step is None:
            self._step = python_step(controller, self.run, measurement, self.errors)
        self.has_observer = bool(getattr(controller, "has_observer", False))
        self._plant_state = None
        self._actuation_port = self._plant_context = None
        self.actuation: np.ndarray | None = None  # RunOutcome.actuation, if recorded
        self.count = 0  # control steps taken
        self._steps = steps
        self.failure: str | None = None
        self._state_port = self.DeclareVectorInputPort("plant_state", 2 * NUM_JOINTS)
        self._tau_index = self.DeclareDiscreteState(NUM_JOINTS)
        self.DeclarePeriodicDiscreteUpdateEvent(control_period, 0.0, self._update)
        self.DeclareStateOutputPort("tau", self._tau_index)

    def read_state_from(self, plant_context) -> None:
        """Read x = (q, q̇) straight from the plant's continuous state in its (root-owned)
        context instead of evaluating the input port: at an update the port's value is that
        very vector, and the port's evaluation (through the diagram, copied into a new array)
        costs ≈ 2 µs a step, 5 % of a run. The view stays valid while the simulator's context
        lives; the input port stays declared and connected (the dependency is explicit)."""
        self._plant_state = plant_context.get_continuous_state_vector().get_value()

    def record_actuation(self, plant: MultibodyPlant, plant_context) -> None:
        """Read the plant's actuation input at every control instant, before the instant's
        updates, into `actuation` (RunOutcome.actuation): with a drive only (≈ 2 µs a step)."""
        self._actuation_port, self._plant_context = plant.get_actuation_input_port(), plant_context
        self.actuation = np.full((self._steps, NUM_JOINTS), np.nan)

    def hold_initially(self, context, torque: np.ndarray) -> None:
        """The held torque before the first update (what a delay samples at t₀)."""
        self.GetMyMutableContextFromRoot(context).SetDiscreteState(torque)

    def _update(self, context, discrete_state) -> EventStatus:
        k = self.count
        if k >= self._steps:  # past the requested duration: hold the last torque
            return _DID_NOTHING
        if self._actuation_port is not None:
            self.actuation[k] = self._actuation_port.Eval(self._plant_context)
        x = self._plant_state if self._plant_state is not None else self._state_port.Eval(context)
        ok = self._step(k, context.get_time(), x)
        self.count = k + 1
        if not ok:
            self.failure = self.errors[0] if self.errors else self._describe_failure(k)
            return EventStatus.ReachedTermination(self, self.failure)
        discrete_state.set_value(self.run.record[k, TORQUE])  # the only discrete group
        return _SUCCEEDED

    def release(self) -> None:
        """Drop what the run recorded and holds. The adapter itself is never freed: its bound
        update callback, held by Drake's C++ event, makes a cycle the garbage collector cannot
        see (measured: ≈ 10 MB kept per 10 s run, which a sweep's worker would accumulate)."""
        self.run = None
        self._step = self._plant_state = None
        self._actuation_port = self._plant_context = None

    def _describe_failure(self, k: int) -> str:
        return describe_failure(self.run, k)



def make_simulator(diagram, sim) -> Simulator:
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
    return simulator


def build_closed_loop(builder: DiagramBuilder, *, variation: PlantVariation, forces: JointForces,
                      torque_source, actuator: Actuator | None = None,
                      ) -> tuple[MultibodyPlant, DriveSystems | None]:
    """The true plant driven by `torque_source` (a system whose output 0 is τ and whose
    input 0, if any, takes the plant state) through the drive `actuator` (None or neutral: τ
    straight to the plant), with the condition's friction and disturbance: the one diagram of
    a run, and of its floor (`simulate_floor`). Returns the plant and the drive's systems."""
    # No SceneGraph: the model has visual geometry only (no contact), and nothing here
    # draws it, so a SceneGraph would only add per-step bookkeeping (≈ 1 µs per step).
    plant = MultibodyPlant(0.0)
    add_puma(plant, variation=variation)
    add_friction(plant, forces)
    plant.Finalize()
    plant = builder.AddSystem(plant)
    source = builder.AddSystem(torque_source)
    if source.num_input_ports() > 0:
        builder.Connect(plant.get_state_output_port(), source.get_input_port(0))
    drive = None
    if actuator is not None and actuator.present:
        drive = DriveSystems(builder, actuator, source.get_output_port(0),
                             plant.get_actuation_input_port())
    else:
        builder.Connect(source.get_output_port(0), plant.get_actuation_input_port())
    disturbance = disturbance_source(forces)
    if disturbance is not None:
        disturbance = builder.AddSystem(disturbance)
        builder.Connect(disturbance.get_output_port(0), plant.get_applied_generalized_force_input_port())
    return plant, drive


def simulate_floor(*, params: Params, condition_name: str) -> float:
    """Wall time [s] of a run's diagram with the controller replaced by a constant torque
    (g(q(0)) of the nominal model): the same plant, forces, drive, integrator and duration.
    What a run costs above it is the controller's (benchmarks/bench_run.py)."""
    from pydrake.systems.primitives import ConstantVectorSource

    run = run_setup(params, condition_name)
    sim, q0 = run.sim, run.q0
    hold = run.nominal.inverse_dynamics(q0, np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS))
    builder = DiagramBuilder()
    plant, drive = build_closed_loop(builder, variation=run.variation, forces=run.forces,
                                     torque_source=ConstantVectorSource(hold),
                                     actuator=run.actuator)
    simulator = make_simulator(builder.Build(), sim)
    plant.SetPositions(plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), q0)
    if drive is not None:
        drive.initialize(simulator.get_mutable_context())
    start = time.perf_counter()
    simulator.Initialize()
    simulator.AdvanceTo(run.steps * sim.control_period)
    return time.perf_counter() - start


def _empty_log(metadata: dict | None, controller: str, condition: str, duration: float,
               message: str) -> RunLog:
    """The log of a run that never stepped (its controller could not be built)."""
    empty, positions = np.zeros((0, NUM_JOINTS)), np.zeros((0, 3))
    return RunLog(
        t=np.zeros(0), q=empty, q_d=empty, qdot=empty, qdot_d=empty, tau=empty, sliding=empty,
        velocity_estimate=empty, lambda_true=empty, p=positions, p_d=positions,
        metadata={**(metadata or {}), "controller": controller, "condition": condition,
                  "duration_s": duration, "status": "error", "message": message})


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

    `gains` is the resolved gain set (`stsmc.pipeline.control.design.resolve_gains`);
    `progress(fraction)` is called about every 0.5 s of simulated time. The log holds the
    control instants t_k = k·Ts, k = 0 … duration/Ts − 1. `true_uncertainty=False` skips
    the true λ of an uncertain run (≈ 0.16 s per 10 s; sweeps do without it): its
    `lambda_true` is then NaN, and every metric built on it is NaN."""
    from stsmc.pipeline.control import make_controller

    start = time.perf_counter()
    run = run_setup(params, condition_name)
    sim, duration, Ts, steps = run.sim, run.duration, run.control_period, run.steps
    condition, reference, q0 = run.condition, run.reference, run.q0
    nominal, forces, variation, actuator = run.nominal, run.forces, run.variation, run.actuator
    # λ ≡ 0 needs the nominal plant fed the computed torque itself
    lambda_zero = condition.is_nominal and not actuator.present
    lambda_unknown = not lambda_zero and not true_uncertainty
    try:
        controller = make_controller(
            controller_name,
            nominal,
            gains,
            torque_limit=params.controllers.torque_limit,
        )
        controller.reset(q0)
    except Exception as exc:
        from stsmc.pipeline.control.registry import is_plugin

        if not is_plugin(controller_name):
            raise
        message = f"controller {controller_name} raised when built: {type(exc).__name__}: {exc}"
        log = _empty_log(metadata, controller_name, condition_name, duration, message)
        return RunOutcome(log=log, wall_time=time.perf_counter() - start, status="error",
                          message=message, simulation_time=0.0)

    builder = DiagramBuilder()
    adapter = ControllerAdapter(
        controller=controller,
        reference=reference,
        control_period=Ts,
        steps=steps,
        max_joint_error=sim.divergence.max_joint_error,
        max_torque=sim.divergence.max_torque,
        measurement=run.measurement,
    )
    plant, drive = build_closed_loop(builder, variation=variation, forces=forces,
                                     torque_source=adapter, actuator=actuator)
    diagram = builder.Build()
    simulator = make_simulator(diagram, sim)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, q0)
    plant.SetVelocities(plant_context, np.zeros(NUM_JOINTS))
    adapter.read_state_from(plant_context)
    if drive is not None:
        drive.initialize(context)
        adapter.hold_initially(context, actuator.hold)
        adapter.record_actuation(plant, plant_context)

    status, message = "ok", ""
    simulation_start = time.perf_counter()
    simulator.Initialize()
    # Advance in chunks that end on control instants, only to report progress; the
    # integrator stops at every Ts event anyway, so chunking does not change the result.
    # Not `interruptible`: pydrake's AdvanceTo releases the GIL, and its interrupt monitor
    # takes the GIL back at every integrator step to look for signals — in a process with
    # other threads (a Dask worker's event loop) the GIL changes hands there (one scenario in a
    # worker, unpaired: 5.3–5.7 → 4.2 s; paired whole 8-scenario sweeps with the light local
    # cluster, `engine.py`: CPU −3.4 %, wall time within noise; alone in a process: no
    # difference). The adapter's update is Python at every Ts, where CPython runs the signal
    # handlers anyway, so Ctrl-C and SIGTERM still stop a run within one control period.
    chunk_steps = max(1, round(0.5 / Ts))
    k = 0
    try:
        while k < steps and adapter.failure is None:
            k = min(steps, k + chunk_steps)
            simulator.AdvanceTo(k * Ts, interruptible=False)
            if progress is not None:
                progress(k / steps)
    except RuntimeError as exc:  # Drake's integrator gives up when the state blows up
        status, message = "diverged", f"integration failed at t = {context.get_time():.3f} s: {exc}"
    simulation_time = time.perf_counter() - simulation_start
    if adapter.failure is not None:
        status, message = ("error" if adapter.errors else "diverged"), adapter.failure

    n = adapter.count - (1 if adapter.errors else 0)  # the step that raised recorded no τ
    def uncertainty() -> TrueUncertainty:
        return TrueUncertainty(nominal, compiled_model(variation), forces)

    actuation = adapter.actuation
    log, lambda_time = run_log(
        adapter.run, n, certain=lambda_zero,
        uncertainty=None if lambda_unknown else uncertainty, has_observer=adapter.has_observer,
        actuation=None if actuation is None else felt_torque(
            adapter.run.record[:n, TORQUE], actuation, actuator),
        metadata={
            **(metadata or {}),
            "controller": controller_name,
            "condition": condition_name,
            "duration_s": duration,
            "status": status,
            "message": message,
        },
    )
    adapter.release()
    wall = time.perf_counter() - start
    return RunOutcome(log=log, wall_time=wall, status=status, message=message,
                      simulation_time=simulation_time, lambda_time=lambda_time,
                      actuation=actuation)

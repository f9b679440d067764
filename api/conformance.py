"""`check_controller`: does a controller keep the contract stsmc runs it on?

In the spirit of scikit-learn's `check_estimator`: a plugin's author runs it on their own
controller (`stsmc controllers check NAME`) and gets one line per check, each failure saying
what to fix. The checks, in order (a failed check that later ones need stops there):

- spec: a registered `ControllerSpec` that loads, with a dataclass config and design factors
  naming its fields, and a `controllers.<name>` section of the parameter file that fits it;
- interface: `build(model, config, *, control_period, torque_limit)` returns an object with
  `reset(q0)`, `step(t, q, ref)` and a `name`;
- shapes: along the first steps of the reference, `step` returns a `ControlStep` whose τ is
  (6,) and finite, whose `sliding` and `velocity_estimate` are None or (6,), and whose
  observer states are given when `has_observer` says so;
- units: at rest on the reference (e = 0, q̇_d = q̈_d = 0) τ holds the arm against gravity —
  within half of ‖g₀(q)‖ of the nominal g₀(q) — which a torque in N·m with the model's sign
  convention does and one in other units or signs does not;
- determinism: two controllers built from the same config give bit-identical steps on the
  same inputs, and `reset(q0)` makes one repeat itself;
- closed loop: a short run on Drake in each condition finishes with status "ok";
- engine: which simulator a study runs it on — the compiled twin runs only the built-ins'
  compiled steps, so a plugin's study runs go to Drake (`simulators.simulate`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stsmc.pipeline.config import Params, ParamsError, load_params, with_duration
from stsmc.pipeline.control import registry
from stsmc.pipeline.interfaces import CONDITION_NAMES, JOINT_NAMES, ReferenceSample

NUM_JOINTS = len(JOINT_NAMES)
PROBE_STEPS = 50  # control steps of the shapes and determinism checks
# units: ‖τ − g₀(q)‖ at rest on the reference, relative to ‖g₀(q)‖. Every built-in gives 0 there
# (S = 0, no integral yet); a factor of 1000 (kN·m) or a flipped sign gives ≥ 1.
UNITS_TOLERANCE = 0.5


class _Stop(Exception):
    """A failed check that the later ones depend on."""


@dataclass
class Conformance:
    """The outcome of `check_controller`: one line per check, in the order they ran."""

    controller: str
    checks: list[tuple[bool, str]] = field(default_factory=list)  # (passed, "<check>: …")
    engine: str | None = None  # what a study runs it on: "compiled" (the twin) or "drake"

    @property
    def passed(self) -> list[str]:
        return [line for ok, line in self.checks if ok]

    @property
    def failures(self) -> list[str]:
        """One line per failed check, each saying what to fix."""
        return [line for ok, line in self.checks if not ok]

    @property
    def ok(self) -> bool:
        return not self.failures

    def lines(self) -> list[str]:
        """`ok    <check>: …` or `FAIL  <check>: <what to fix>`, in order."""
        return [f"{'ok  ' if ok else 'FAIL'}  {line}" for ok, line in self.checks]

    def summary(self) -> str:
        if self.ok:
            return f"{self.controller}: conforms ({len(self.checks)} checks)"
        return f"{self.controller}: {len(self.failures)} of {len(self.checks)} checks failed"


def check_controller(
    controller: str | registry.ControllerSpec,
    params: Params | str | Path,
    *,
    duration: float = 0.5,
) -> Conformance:
    """Check a registered controller's name, or a `ControllerSpec` (registered for the check's
    duration, in place of one of the same name), on the parameter file `params`; the closed-loop runs last
    `duration` s each. An unknown name or a bad parameter file is a `ParamsError`; everything
    about the controller itself is a line of the returned `Conformance`."""
    name = controller.name if isinstance(controller, registry.ControllerSpec) else str(controller)
    report = Conformance(name)
    registered_here, previous = False, None
    if isinstance(controller, registry.ControllerSpec):
        if name in registry.BUILTIN_NAMES:
            raise ParamsError(f"'{name}' is a built-in controller's name: give your spec another")
        if name in registry.controller_names():
            try:
                previous = registry.get_spec(name)
            except ParamsError:
                previous = None  # a broken entry point of that name: this spec is checked
        if previous is not controller:
            try:
                registry.register(controller)
            except ParamsError as exc:
                report.checks.append((False, f"spec: {exc}"))
                return report
            registered_here = True
    elif name not in registry.controller_names():
        raise registry.unknown_controller(name, "stsmc controllers check")
    try:
        if not isinstance(params, Params):
            params = load_params(params)
        _Checks(name, params, duration, report).run()
    except _Stop:
        pass
    finally:
        if registered_here:  # the registry as it was
            registry.unregister(name)
            if previous is not None and name not in registry.controller_names():
                registry.register(previous)
    return report


class _Checks:
    def __init__(self, name: str, params: Params, duration: float, report: Conformance) -> None:
        self.name, self.params, self.duration, self.report = name, params, duration, report

    def passed(self, line: str) -> None:
        self.report.checks.append((True, line))

    def fail(self, line: str, *, stop: bool = False) -> None:
        self.report.checks.append((False, line))
        if stop:
            raise _Stop

    def run(self) -> None:
        spec, gains = self.spec()
        # Drake (through the nominal model read off its plant) only from here on
        from stsmc.pipeline.sim.run import compiled_model

        self.model = compiled_model()
        self.gains = gains
        probe = self.interface(spec)
        self.shapes(probe)
        self.units()
        self.determinism()
        self.closed_loop()

    # --- the checks --------------------------------------------------------------------------

    def spec(self) -> tuple[registry.ControllerSpec, dict]:
        from stsmc.pipeline.control.design import resolve_gains

        try:
            spec = registry.get_spec(self.name)
        except ParamsError as exc:
            self.fail(f"spec: {exc}", stop=True)
        try:
            gains = resolve_gains(self.params)
        except ParamsError as exc:  # the plugin's own params section among them
            self.fail(f"spec: {exc}", stop=True)
        if spec.builtin:
            self.passed(f"spec: built-in controller '{self.name}' (configured by params "
                        "controllers)")
        else:
            config = spec.config.__name__ if spec.config else "no config"
            factors = ", ".join(spec.design_factors) or "none"
            self.passed(f"spec: ControllerSpec '{self.name}' ({config}; design factors: "
                        f"{factors})")
        return spec, gains

    def build(self) -> Any:
        from stsmc.pipeline.control import make_controller

        try:
            return make_controller(self.name, self.model, self.gains, torque_limit=None)
        except Exception as exc:
            self.fail(f"interface: building it raised {type(exc).__name__}: {exc} (spec.build "
                      "is called as build(model, config, *, control_period, torque_limit))",
                      stop=True)

    def interface(self, spec: registry.ControllerSpec) -> Any:
        controller = self.build()
        kind = type(controller).__name__
        missing = [f"{method}({arguments})" for method, arguments in
                   (("reset", "q0"), ("step", "t, q, ref")) if not callable(getattr(controller, method, None))]
        if missing:
            self.fail(f"interface: {kind} has no method {' or '.join(missing)}: the Controller "
                      "protocol needs reset(q0) and step(t, q, ref) -> ControlStep", stop=True)
        own_name = getattr(controller, "name", None)
        if not isinstance(own_name, str):
            self.fail(f"interface: {kind} has no `name`: set the attribute name = '{self.name}'")
        elif own_name != self.name:
            self.fail(f"interface: {kind}.name is '{own_name}', not its registered name "
                      f"'{self.name}': set name = '{self.name}'")
        else:
            self.passed(f"interface: {kind} with reset(q0), step(t, q, ref) and name "
                        f"'{own_name}'")
        return controller

    def probe(self) -> list[tuple[float, np.ndarray, ReferenceSample]]:
        """The first PROBE_STEPS control instants of the run: (t_k, q_k, reference at t_k), q
        closing in on the reference from the run's initial error."""
        from stsmc.pipeline.control.reference import Reference

        reference = Reference(self.params.reference)
        Ts = self.params.simulation.control_period
        q0 = reference.initial_position()
        steps = []
        for k in range(PROBE_STEPS):
            t = k * Ts
            ref = reference(t)
            shrink = 1.0 - k / PROBE_STEPS
            steps.append((t, ref.q + shrink * (q0 - reference(0.0).q), ref))
        return steps

    def drive(self, controller: Any, steps) -> list[Any]:
        """`controller.step` along `steps` from reset(q_0), each input a fresh array."""
        controller.reset(steps[0][1].copy())
        return [controller.step(t, q.copy(), ReferenceSample(*(x.copy() for x in ref)))
                for t, q, ref in steps]

    def shapes(self, controller: Any) -> None:
        steps = self.probe()
        try:
            controller.reset(steps[0][1].copy())
        except Exception as exc:
            self.fail(f"shapes: reset(q0) raised {type(exc).__name__}: {exc} (q0: the measured "
                      f"position, shape ({NUM_JOINTS},) [rad])", stop=True)
        observer = bool(getattr(controller, "has_observer", False))
        for k, (t, q, ref) in enumerate(steps):
            try:
                out = controller.step(t, q.copy(), ReferenceSample(*(x.copy() for x in ref)))
            except Exception as exc:
                self.fail(f"shapes: step(t, q, ref) raised {type(exc).__name__}: {exc} at step {k} "
                          f"(t = {t:.3f} s; q, ref.q/v/a: shape ({NUM_JOINTS},) in rad, rad/s, "
                          "rad/s²)", stop=True)
            problem = _step_problem(out, observer)
            if problem:
                self.fail(f"shapes: at step {k} (t = {t:.3f} s) {problem}", stop=True)
        self.passed(f"shapes: {PROBE_STEPS} steps, τ ({NUM_JOINTS},) finite; sliding, "
                    f"velocity_estimate{' and z1…z3' if observer else ''} None or "
                    f"({NUM_JOINTS},)")

    def units(self) -> None:
        from stsmc.pipeline.control.reference import Reference

        controller = self.build()
        q = Reference(self.params.reference)(0.0).q
        rest = ReferenceSample(q.copy(), np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS))
        try:
            controller.reset(q.copy())
            tau = np.asarray(controller.step(0.0, q.copy(), rest).tau, dtype=float)
        except Exception as exc:
            self.fail(f"units: step at rest on the reference raised {type(exc).__name__}: {exc}",
                      stop=True)
        gravity = self.model.terms(q, np.zeros(NUM_JOINTS)).gravity
        off = float(np.linalg.norm(tau - gravity) / np.linalg.norm(gravity))
        if not off <= UNITS_TOLERANCE:
            self.fail(f"units: at rest on the reference (e = 0, q̇_d = q̈_d = 0) τ = "
                      f"{_vector(tau)} N·m, but holding the arm takes g₀(q) = {_vector(gravity)} "
                      f"N·m (off by {off:.0%} of ‖g₀‖, allowed {UNITS_TOLERANCE:.0%}): give τ "
                      "in N·m with M(q)q̈ + C(q, q̇)q̇ + g(q) = τ, gravity from "
                      "model.terms(q, v).gravity")
        else:
            self.passed(f"units: at rest on the reference τ is g₀(q) in N·m to {off:.1%} of "
                        f"‖g₀‖ (allowed {UNITS_TOLERANCE:.0%})")

    def determinism(self) -> None:
        steps = self.probe()
        first, second = self.build(), self.build()
        try:
            a, b = self.drive(first, steps), self.drive(second, steps)
            again = self.drive(first, steps)
        except Exception as exc:  # passed once in `shapes`: fails only on a second instance
            self.fail(f"determinism: a second run of the same steps raised {type(exc).__name__}: "
                      f"{exc}: a controller must give the same steps every time")
            return
        k = _first_difference(a, b)
        if k is not None:
            self.fail(f"determinism: two controllers built from the same config gave different "
                      f"steps at step {k} (t = {steps[k][0]:.3f} s, τ apart by "
                      f"{_apart(a[k], b[k]):.3g} N·m): seed any randomness from the config; no "
                      "global RNG, clock or state shared between instances")
            return
        k = _first_difference(a, again)
        if k is not None:
            self.fail(f"determinism: after reset(q0) the same inputs gave different steps at "
                      f"step {k} (t = {steps[k][0]:.3f} s, τ apart by {_apart(a[k], again[k]):.3g}"
                      " N·m): reset(q0) must re-initialise every internal state")
            return
        self.passed(f"determinism: two instances, and one after reset(q0), bit-identical over "
                    f"{PROBE_STEPS} steps")

    def closed_loop(self) -> None:
        from stsmc.pipeline.sim.drake import simulate_run
        from stsmc.pipeline.sim.twin import TwinUnsupported, simulate_run_twin

        params = with_duration(self.params, self.duration)
        run = dict(params=params, controller_name=self.name, gains=self.gains,
                   true_uncertainty=False)
        for condition in CONDITION_NAMES:  # the first that stops is the line
            outcome = simulate_run(condition_name=condition, **run)
            if outcome.status != "ok":
                self.fail(f"closed loop: the {self.duration:g} s run on Drake ({condition}) "
                          f"stopped, {outcome.status}: {outcome.message}")
                break
        else:
            self.passed(f"closed loop: {self.duration:g} s on Drake, "
                        f"{' and '.join(CONDITION_NAMES)}: status ok")
        try:
            twin = simulate_run_twin(condition_name=CONDITION_NAMES[-1], **run)
        except TwinUnsupported as exc:
            self.report.engine = "drake"
            self.passed(f"engine: a study runs it on drake ({exc})")
            return
        self.report.engine = "compiled"
        if twin.status != "ok":
            self.fail(f"engine: the compiled twin's {self.duration:g} s run stopped, "
                      f"{twin.status}: {twin.message}")
        else:
            self.passed("engine: a study runs it on the compiled twin (the built-in compiled "
                        "step), its Drake check on Drake")


def _step_problem(out: Any, observer: bool) -> str | None:
    """What is wrong with one `step`'s return value, or None."""
    if not all(hasattr(out, name) for name in ("tau", "sliding", "velocity_estimate")):
        return (f"step() returned {type(out).__name__}, not a ControlStep: return "
                "stsmc.api.ControlStep(tau=…, sliding=…, velocity_estimate=…)")
    tau = _array(out.tau)
    if tau is None or tau.shape != (NUM_JOINTS,):
        shape = "no array" if tau is None else f"shape {tau.shape}"
        return f"ControlStep.tau has {shape}, expected ({NUM_JOINTS},): one torque per joint in N·m"
    if not np.all(np.isfinite(tau)):
        joints = ", ".join(JOINT_NAMES[i] for i in np.flatnonzero(~np.isfinite(tau)))
        return f"ControlStep.tau is not finite on {joints}: return finite torques in N·m"
    optional = [("sliding", "rad/s"), ("velocity_estimate", "rad/s")]
    if observer:
        optional += [("z1", "rad"), ("z2", "rad/s"), ("z3", "rad/s²")]
    for name, unit in optional:
        value = getattr(out, name, None)
        if value is None:
            if name.startswith("z"):
                return (f"has_observer is True but ControlStep.{name} is None: give the observer's "
                        f"states, or set has_observer = False")
            continue
        array = _array(value)
        if array is None or array.shape != (NUM_JOINTS,):
            shape = "no array" if array is None else f"shape {array.shape}"
            return (f"ControlStep.{name} has {shape}, expected None or ({NUM_JOINTS},) "
                    f"[{unit}]")
    return None


def _array(value: Any) -> np.ndarray | None:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None


def _fields(step: Any) -> list[np.ndarray]:
    values = (dataclasses.astuple(step) if dataclasses.is_dataclass(step)
              else (step.tau, step.sliding, step.velocity_estimate))
    return [np.asarray(np.nan if v is None else v, dtype=float) for v in values]


def _same(x: Any, y: Any) -> bool:
    return all(np.array_equal(u, v, equal_nan=True)
               for u, v in zip(_fields(x), _fields(y), strict=True))


def _first_difference(a: list[Any], b: list[Any]) -> int | None:
    return next((k for k, (x, y) in enumerate(zip(a, b, strict=True)) if not _same(x, y)), None)


def _apart(x: Any, y: Any) -> float:
    return float(np.max(np.abs(np.asarray(x.tau, dtype=float) - np.asarray(y.tau, dtype=float))))


def _vector(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.3g}" for v in values) + "]"

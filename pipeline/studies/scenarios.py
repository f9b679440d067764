"""The paper's unknowns as a scenario space (method §7): scenario i of a sweep as a `Params`.

Sampling. The factors that vary (not `fixed`) span a unit cube, sampled by a scrambled Sobol
sequence (`scipy.stats.qmc.Sobol`, seeded by `sweep.seed`); scenario i is the sequence's i-th
point, so it is the same for the same (seed, i) whatever N, the worker count or the order of
completion. What is random but not a factor — the initial error's sign on each joint and the
measurement noise — comes from the scenario's own `numpy.random.SeedSequence(seed,
spawn_key=(i,))` (the i-th child of `SeedSequence(seed).spawn`).

A scenario is paired: one `Params` serves every controller × condition of the scenario, with
the gains designed by the rules for its uncertain plant (`stsmc.pipeline.control.design`), as a
single run's are. Scales act on this file's `conditions.uncertain` (the toolbox friction and
the default disturbance); the certain condition stays the nominal plant.

Reference families (all within this model's joint limits, checked when the file is loaded
at the largest amplitude scale and initial error):
- `sinusoid`: `reference` of params.yaml, amplitudes × scale, every joint at the factor's
  frequency;
- `van_script`: the trajectory of the public script reproducing M. Van et al.'s papers (method §3,
  not the paper's authors): q_d = [sin ωt − 0.5, 1.5 cos(ωt + π/3) − 1.3, sin(ωt + π/3) − 0.2,
  0, 0, 0]. Its offsets (−0.5, −1.3, −0.2) put joints 2 and 3 outside this model's limits
  (j2 reaches −2.8 rad, limit −0.785; j3 0.8 rad, limit 0.785), so it is mapped: its shape
  (amplitudes 1, 1.5, 1 rad and phases 0, 5π/6, π/3 — cos x = sin(x + π/2)) is kept, centred on
  params.yaml's reference offsets (0, π/4, −π/2, …) like the sinusoid; joints 4–6 are held;
- `setpoint`: `reference.setpoint` (amplitude and frequency unused).

Integration step. Coulomb friction F_c·tanh(q̇/v_s) is stiff for small v_s: its Jacobian
M⁻¹·F_c/v_s has eigenvalues up to ≈ 11·(friction scale)/v_s [1/s] on this arm (7.8 along the
default reference), and fixed-step
RK3 is stable only for h·λ ≤ 2.51. A scenario's `simulation.max_step` is therefore
min(params' max_step, 1.25/λ_max) — half the stability limit — with λ_max from the true plant
along the scenario's reference; the default v_s = 0.01 rad/s needs no reduction at 1 ms.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from stsmc.pipeline.config import (
    REFERENCE_FAMILIES,
    FactorsConfig,
    Params,
    ParamsError,
    ReferenceConfig,
    params_from_dict,
)

# The public script's trajectory (method §3), as q_d,i = c_i + A_i sin(ω t + φ_i): its shape.
VAN_SCRIPT_AMPLITUDE = (1.0, 1.5, 1.0, 0.0, 0.0, 0.0)  # rad
VAN_SCRIPT_PHASE = (0.0, 5.0 * math.pi / 6.0, math.pi / 3.0, 0.0, 0.0, 0.0)  # rad
VAN_SCRIPT_OFFSET = (-0.5, -1.3, -0.2, 0.0, 0.0, 0.0)  # rad, the script's (outside the limits)
RK3_STABILITY_MARGIN = 1.25  # h·λ_max ≤ this: half of RK3's real-axis stability limit 2.51
STIFFNESS_SAMPLES = 50  # reference samples at which the friction stiffness is evaluated


def factor_names(factors: FactorsConfig) -> list[str]:
    return factors.names()


def varying_factors(factors: FactorsConfig) -> list[str]:
    """The factors that span the Sobol cube, in the file's order (its dimensions)."""
    return [name for name in factor_names(factors) if factors.spec(name).varies]


# The design factors of the controllers added beside the paper's three (the method §11 baselines;
# a plugin's are added to these): they span a second Sobol sequence of their own, so that adding
# a controller to a sweep leaves every scenario of the paper's three as it was (the first
# sequence's dimensions, and so its points, do not change).
ADDED_CONTROLLER_FACTORS = ("computed_torque_bandwidth", "boundary_layer_gain_margin",
                            "boundary_layer_width")
ADDED_SEQUENCE_KEY = 11  # SeedSequence(sweep.seed, spawn_key=(-, 11)): the second sequence's seed


def added_controller_factors(factors: FactorsConfig) -> set[str]:
    """The design factors of the controllers beside the paper's three (baselines, plugins)."""
    return set(ADDED_CONTROLLER_FACTORS) | set(factors.plugin_factors)



def _sobol(params: Params, dims: int, seed=None):
    from scipy.stats import qmc

    rng = np.random.default_rng(params.sweep.seed if seed is None else seed)
    return qmc.Sobol(d=dims, scramble=True, rng=rng)


def _sequence(params: Params, dims: int, count: int, start: int, seed=None) -> np.ndarray:
    if dims == 0:
        return np.zeros((count, 0))
    sobol = _sobol(params, dims, seed)
    if start:
        sobol.fast_forward(start)
    with warnings.catch_warnings():  # N need not be a power of 2: balance is not claimed
        warnings.simplefilter("ignore", UserWarning)
        return sobol.random(count)


def unit_points(params: Params, count: int, start: int = 0) -> np.ndarray:
    """Points start … start+count−1 of the sweep's scrambled Sobol sequence, shape (count, d), in
    `varying_factors` order; the sequence is skipped to `start` (fast_forward), not generated up
    to it. The added controllers' design factors (ADDED_CONTROLLER_FACTORS, plugins') come from a
    second scrambled Sobol sequence of their own, seeded from (sweep.seed, ADDED_SEQUENCE_KEY)."""
    factors = params.sweep.factors
    names = varying_factors(factors)
    added = added_controller_factors(factors)
    first = [n for n in names if n not in added]
    second = [n for n in names if n in added]
    seed = np.random.SeedSequence(params.sweep.seed, spawn_key=(0, ADDED_SEQUENCE_KEY))
    columns = dict(zip(first, _sequence(params, len(first), count, start).T, strict=True))
    columns |= dict(zip(second, _sequence(params, len(second), count, start, seed).T, strict=True))
    if not names:
        return np.zeros((count, 0))
    return np.stack([columns[n] for n in names], axis=1)


def scenario_point(params: Params, index: int) -> np.ndarray:
    """Scenario `index`'s point of the sweep's Sobol sequence (`unit_points`, skipped to it):
    what a study's client hands its tasks, so that a worker draws none (it would import
    scipy.stats for it)."""
    return unit_points(params, 1, start=index)[0]


def factor_values(params: Params, point: np.ndarray) -> dict[str, Any]:
    """Every factor's value at one point of the unit cube (fixed factors: their value)."""
    factors = params.sweep.factors
    coordinate = dict(zip(varying_factors(factors), point, strict=True))
    return {name: factors.spec(name).value_at(float(coordinate.get(name, 0.0)))
            for name in factor_names(factors)}


def family_reference(
    base: ReferenceConfig, family: str, *, amplitude_scale: float, frequency: float,
    initial_error: list[float],
) -> ReferenceConfig:
    """The reference of a family (module docstring) with the scenario's scale and frequency."""
    if family not in REFERENCE_FAMILIES:
        raise ValueError(f"unknown reference family {family!r}")
    if family == "setpoint":
        return dataclasses.replace(base, profile="setpoint", initial_error=list(initial_error))
    if family == "sinusoid":
        amplitude, phase = base.amplitude, base.phase
    else:
        amplitude, phase = VAN_SCRIPT_AMPLITUDE, VAN_SCRIPT_PHASE
    return dataclasses.replace(
        base,
        profile="sinusoid",
        amplitude=[amplitude_scale * a for a in amplitude],
        frequency=[frequency] * len(base.frequency),
        phase=list(phase),
        initial_error=list(initial_error),
    )


def _reference_extent(reference: ReferenceConfig) -> tuple[np.ndarray, np.ndarray]:
    """Smallest and largest q_d the reference can reach at any time [rad]."""
    if reference.profile == "setpoint":
        centre, swing = np.asarray(reference.setpoint), np.zeros(len(reference.setpoint))
    else:
        centre, swing = np.asarray(reference.offset), np.abs(np.asarray(reference.amplitude))
    return centre - swing, centre + swing


def check_scenario_space(params: Params, *, source: str) -> None:
    """Every family of the sweep, at its largest amplitude scale, stays inside the joint limits,
    and the largest initial error leaves one sign per joint with q(0) inside them."""
    from stsmc.pipeline.control.reference import urdf_joint_limits

    factors = params.sweep.factors
    lower, upper = urdf_joint_limits()
    largest_error = factors.initial_error.largest
    if 2.0 * largest_error > float(np.min(upper - lower)):
        raise ParamsError(f"{source}: sweep.factors.initial_error: {largest_error:g} rad is more than "
                          "half the narrowest joint range")
    for family in factors.reference_family.values:
        reference = family_reference(
            params.reference, family, amplitude_scale=factors.amplitude_scale.largest,
            frequency=factors.reference_frequency.largest, initial_error=[0.0] * 6,
        )
        low, high = _reference_extent(reference)
        for i in range(len(low)):
            if low[i] < lower[i] or high[i] > upper[i]:
                raise ParamsError(
                    f"{source}: sweep.factors: reference family '{family}' at amplitude_scale "
                    f"{factors.amplitude_scale.largest:g} leaves joint j{i + 1}'s limits: q_d spans "
                    f"[{low[i]:.3f}, {high[i]:.3f}] rad, allowed [{lower[i]:.3f}, {upper[i]:.3f}] rad"
                )


@dataclass(frozen=True)
class Scenario:
    index: int  # i: the Sobol point and the SeedSequence spawn key
    seed: int  # -, the runs' simulation.seed (measurement noise), from SeedSequence(seed, i)
    factors: dict[str, Any]  # every factor's value
    params: Params  # everything a run of this scenario reads


def _initial_error(reference: ReferenceConfig, magnitude: float, signs: np.ndarray) -> list[float]:
    """magnitude·sign per joint, the sign flipped on a joint where q(0) would leave its limits
    (check_scenario_space guarantees the flipped one fits)."""
    from stsmc.pipeline.control.reference import Reference, urdf_joint_limits

    lower, upper = urdf_joint_limits()
    start = Reference(dataclasses.replace(reference, initial_error=[0.0] * 6))(0.0).q
    error = magnitude * signs
    outside = (start + error < lower) | (start + error > upper)
    error[outside] = -error[outside]
    return [float(e) for e in error]


def friction_stiffness(params: Params) -> float:
    """λ_max [1/s]: the largest eigenvalue of M⁻¹(q)·diag(B + F_c/v_s) of the uncertain plant
    along the reference (q̇ = 0, where tanh is steepest); 0 without friction."""
    from stsmc.models.puma560 import DrakeDynamics
    from stsmc.pipeline.control.reference import Reference
    from stsmc.pipeline.sim.run import plant_variation

    condition = params.conditions.uncertain
    damping = (np.asarray(condition.viscous_friction)
               + np.asarray(condition.coulomb_friction) / condition.coulomb_smoothing_velocity)
    if not damping.any():
        return 0.0
    plant = DrakeDynamics(variation=plant_variation(condition))
    reference = Reference(params.reference)
    times = np.linspace(0.0, params.simulation.duration, STIFFNESS_SAMPLES)
    positions = np.vstack([reference(times).q, reference.initial_position()])
    return max(
        float(np.linalg.eigvals(np.linalg.solve(plant.mass_matrix(q), np.diag(damping))).real.max())
        for q in positions
    )


# The design factors (method §9, §11) and the `controllers` keys they set; which of them each
# built-in controller has (what `stsmc tune` searches for it). A plugin's are its spec's
# `design_factors` (`design_factor_paths`, `controller_design_factors`).
DESIGN_FACTORS = {
    "sliding_slope": ("sliding_slope",),
    "gamma_margin": ("bounds", "gamma_margin"),
    "rate_margin": ("bounds", "rate_margin"),
    "tsmc_gain_margin": ("tsmc", "gain_margin"),
    "esmc_gain_margin": ("esmc", "gain_margin"),
    "hostsmc_gain_margin": ("hostsmc", "gain_margin"),
    "observer_accuracy": ("observer", "accuracy_factor"),
    "hostsmc_rule": ("hostsmc", "rule"),
    "reaching_time": ("reaching_time",),
    "computed_torque_bandwidth": ("computed_torque", "bandwidth"),
    "boundary_layer_gain_margin": ("boundary_layer", "gain_margin"),
    "boundary_layer_width": ("boundary_layer", "layer_width"),
    # optional (method §13): a controller's own α, null for the shared one
    "tsmc_sliding_slope": ("tsmc", "sliding_slope"),
    "esmc_sliding_slope": ("esmc", "sliding_slope"),
    "hostsmc_sliding_slope": ("hostsmc", "sliding_slope"),
}
OWN_SLOPE_FACTORS = {"tsmc": "tsmc_sliding_slope", "esmc": "esmc_sliding_slope",
                     "hostsmc": "hostsmc_sliding_slope"}
PER_JOINT_FACTORS = ("sliding_slope", "computed_torque_bandwidth",
                     *OWN_SLOPE_FACTORS.values())  # one value for every joint (or null)
# Each controller's design factors; one the file leaves out (an optional factor, a plugin's)
# is skipped by whoever searches them (`present_design_factors`).
CONTROLLER_DESIGN_FACTORS = {
    "tsmc": ("sliding_slope", "gamma_margin", "tsmc_gain_margin", "tsmc_sliding_slope"),
    "esmc": ("sliding_slope", "rate_margin", "observer_accuracy", "esmc_gain_margin",
             "esmc_sliding_slope"),
    "hostsmc": ("sliding_slope", "rate_margin", "observer_accuracy", "hostsmc_gain_margin",
                "hostsmc_rule", "hostsmc_sliding_slope"),
    "computed_torque": ("computed_torque_bandwidth",),
    "boundary_layer": ("sliding_slope", "gamma_margin", "boundary_layer_gain_margin",
                       "boundary_layer_width"),
}


def design_factor_paths() -> dict[str, tuple[str, ...]]:
    """Every design factor (built-in and registered plugins') → the `controllers` keys it sets."""
    from stsmc.pipeline.control.registry import plugin_design_factors

    plugins = {name: (controller, key)
               for name, (controller, key, _) in plugin_design_factors().items()}
    return {**DESIGN_FACTORS, **plugins}


def controller_design_factors(controller: str) -> tuple[str, ...]:
    """The design factors of one controller (a plugin's: its spec's `design_factors`)."""
    if controller in CONTROLLER_DESIGN_FACTORS:
        return CONTROLLER_DESIGN_FACTORS[controller]
    from stsmc.pipeline.control.registry import get_spec

    return tuple(get_spec(controller).design_factors)


def present_design_factors(controller: str, factors: FactorsConfig) -> tuple[str, ...]:
    """The controller's design factors for a study of `factors`: without its own α when the
    file leaves that optional factor out, and without the shared α when its own is a factor
    that is never null (the shared one then cannot move its runs)."""
    own = OWN_SLOPE_FACTORS.get(controller)
    names = [n for n in controller_design_factors(controller)
             if n != own or n in factors.names()]
    if own in names and "sliding_slope" in names and None not in factors.spec(own).values:
        names.remove("sliding_slope")
    return tuple(names)


def apply_design(controllers: dict[str, Any], values: dict[str, Any]) -> None:
    """Set the `controllers` keys (a parameter dict's section) of the design factors in `values`."""
    for name, path in design_factor_paths().items():
        if name not in values:
            continue
        value = values[name]
        if name in PER_JOINT_FACTORS and value is not None:  # null: a controller's shared α
            value = [float(value)] * 6
        section = controllers
        for key in path[:-1]:
            section = section.setdefault(key, {})  # a plugin's section may be absent
        section[path[-1]] = value


def scenario(params: Params, index: int, point: np.ndarray | None = None) -> Scenario:
    """Scenario `index` of the sweep (`point`: its Sobol point, if already computed)."""
    sweep = params.sweep
    point = scenario_point(params, index) if point is None else np.asarray(point, dtype=float)
    values = factor_values(params, point)
    seeds = np.random.SeedSequence(sweep.seed, spawn_key=(index,)).spawn(2)
    signs = np.where(np.random.default_rng(seeds[0]).random(6) < 0.5, -1.0, 1.0)
    noise_seed = int(seeds[1].generate_state(1)[0])
    return setup_scenario(params, index, values, signs=signs, noise_seed=noise_seed)


def setup_scenario(params: Params, index: int, values: dict[str, Any], *, signs: np.ndarray,
                   noise_seed: int) -> Scenario:
    """The scenario of given factor `values` (every factor's), initial-error `signs` (±1 per
    joint, flipped where q(0) would leave the limits) and measurement-noise seed: what a
    sweep draws from (seed, i), and what a calibration searches."""
    sweep = params.sweep
    signs = np.asarray(signs, dtype=float).copy()
    data = params.to_dict()
    reference = family_reference(
        params.reference, values["reference_family"], amplitude_scale=values["amplitude_scale"],
        frequency=values["reference_frequency"], initial_error=[0.0] * 6,
    )
    reference = dataclasses.replace(
        reference, initial_error=_initial_error(reference, values["initial_error"], signs))
    data["reference"] = dataclasses.asdict(reference)
    base = params.conditions.uncertain
    payload_moment = 0.4 * values["payload_mass"] * values["payload_radius"] ** 2
    data["conditions"]["uncertain"].update(
        payload_mass=values["payload_mass"],
        payload_inertia=[payload_moment] * 3,
        link_mass_scale=values["link_mass_scale"],
        viscous_friction=[values["friction_scale"] * b for b in base.viscous_friction],
        coulomb_friction=[values["friction_scale"] * c for c in base.coulomb_friction],
        coulomb_smoothing_velocity=values["coulomb_smoothing_velocity"],
        disturbance_amplitude=[values["disturbance_scale"] * a for a in base.disturbance_amplitude],
    )
    simulation = data["simulation"]
    simulation.update(duration=sweep.duration, control_period=values["control_period"],
                      seed=noise_seed)
    simulation["measurement"].update(noise_std=values["noise_std"],
                                     quantization=values["quantization"])
    limits = {s.name: s.limits for s in sweep.torque_limit_sets}
    data["controllers"]["torque_limit"] = limits.get(values["torque_limit"])
    apply_design(data["controllers"], values)
    values = apply_mechanisms(data, values)
    source = f"{params.source or '<params>'} scenario {index}"
    scenario_params = params_from_dict(data, source=source)
    stiffness = friction_stiffness(scenario_params)
    if stiffness * simulation["max_step"] > RK3_STABILITY_MARGIN:
        simulation["max_step"] = RK3_STABILITY_MARGIN / stiffness
        scenario_params = params_from_dict(data, source=source)
    return Scenario(index=index, seed=noise_seed, factors=values, params=scenario_params)


def apply_mechanisms(data: dict[str, Any], values: dict[str, Any]) -> dict[str, Any]:
    """The optional setup factors of method §13 that `values` has, into a parameter dict
    (`simulation`, the bounds' horizon); returns `values` with each as simulated.

    - duration: simulation.duration; a run longer than controllers.bounds.horizon stretches
      the horizon to it, so the gains' bounds cover λ over the whole run (a shorter run keeps
      the horizon: its gains are those of the longer run it is part of);
    - computation_delay: simulation.computation_delay;
    - actuator_lag: simulation.actuator_lag, a drawn T below MIN_ACTUATOR_LAG as 0 (no lag),
      and max_step at most 1.25·T, half of RK3's stability limit for the lag's pole −1/T (the
      same margin as for the stiff friction, which `setup_scenario` applies after this)."""
    from stsmc.pipeline.config.simulation import MIN_ACTUATOR_LAG
    from stsmc.pipeline.config.validation import LAG_STEP_RATIO

    simulation = data["simulation"]
    if "duration" in values:
        simulation["duration"] = float(values["duration"])
        bounds = data["controllers"]["bounds"]
        bounds["horizon"] = max(bounds["horizon"], simulation["duration"])
    if "computation_delay" in values:
        simulation["computation_delay"] = int(values["computation_delay"])
    if "actuator_lag" in values:
        lag = float(values["actuator_lag"])
        if lag < MIN_ACTUATOR_LAG:
            lag = 0.0
            values = {**values, "actuator_lag": lag}
        simulation["actuator_lag"] = lag
        if lag > 0.0:
            simulation["max_step"] = min(simulation["max_step"], LAG_STEP_RATIO * lag)
    return values

"""Typed parameters of a reproduction, loaded from one YAML file (`params.yaml`).

Every field carries its unit in a comment. Loading is strict: an unknown key, a missing
key, a wrong type or an out-of-range value is a `ParamsError` whose one-line message names
the file, the dotted key and what is allowed. The same file is DVC's `params.yaml`; each
top-level section belongs to one pipeline stage.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from stsmc.pipeline.interfaces import CONDITION_NAMES

N = 6  # joints of the PUMA 560
SIMULATION_SECTIONS = ("simulation", "reference", "conditions", "controllers")


class ParamsError(ValueError):
    """A parameter file that cannot be used; the message is one line for the user."""


def _positive(**extra: Any) -> dict[str, Any]:
    return {"min": 0.0, "min_exclusive": True, **extra}


def _nonneg(**extra: Any) -> dict[str, Any]:
    return {"min": 0.0, **extra}


def vec(meta: dict[str, Any] | None = None, *, length: int = N) -> Any:
    """A list of `length` floats, each checked against `meta`'s bounds."""
    return field(metadata={"length": length, **(meta or {})})


# ----------------------------------------------------------------------------- sections


@dataclass(frozen=True)
class DivergenceConfig:
    max_joint_error: float = field(metadata=_positive())  # rad; |q − q_d| beyond this stops the run
    max_torque: float = field(metadata=_positive())  # N·m; |τ| beyond this stops the run


@dataclass(frozen=True)
class MeasurementConfig:
    """What the controllers measure of q (SPEC §2: off in the paper's conditions). Acts on the
    controllers' input only; the logged q is always the true state."""

    noise_std: float = field(metadata=_nonneg(max=1.0))  # rad, σ of Gaussian noise on each q_i
    quantization: Literal["none", "encoder"]  # encoder: q_i rounded to 2π/(counts·|G_i|)
    encoder_counts: int = field(metadata={"min": 1})  # counts per motor revolution (encoder)


@dataclass(frozen=True)
class SimulationConfig:
    duration: float = field(metadata=_positive(max=3600.0))  # s, simulated time of each run
    control_period: float = field(metadata=_positive(max=0.1))  # s, Ts of the zero-order hold
    integrator: Literal["runge_kutta2", "runge_kutta3", "runge_kutta5", "radau3", "implicit_euler"]
    error_control: bool  # -, true: variable step to `accuracy`; false: fixed steps of max_step
    max_step: float = field(metadata=_positive())  # s, integrator's largest step
    accuracy: float = field(metadata=_positive(max=1.0))  # -, target accuracy (error-controlled)
    divergence: DivergenceConfig
    measurement: MeasurementConfig
    seed: int = field(metadata={"min": 0})  # -, seeds the measurement noise (none in the paper)


@dataclass(frozen=True)
class ReferenceConfig:
    # sinusoid: q_d,i(t) = offset_i + amplitude_i · sin(2π frequency_i t + phase_i)   (C∞)
    # setpoint: q_d(t) = setpoint (constant), the robot starting at setpoint + initial_error
    profile: Literal["sinusoid", "setpoint"]
    offset: list[float] = vec()  # rad
    amplitude: list[float] = vec(_nonneg())  # rad
    frequency: list[float] = vec(_nonneg(max=50.0))  # Hz
    phase: list[float] = vec()  # rad
    setpoint: list[float] = vec()  # rad (profile: setpoint)
    initial_error: list[float] = vec()  # rad, q(0) − q_d(0): shows the reaching phase


@dataclass(frozen=True)
class UncertaintyConfig:
    """The true plant of a condition. All zero / one = the nominal model (λ = 0)."""

    payload_mass: float = field(metadata=_nonneg(max=50.0))  # kg, rigidly held at the flange
    payload_com: list[float] = vec(length=3)  # m, in the link-6 frame
    payload_inertia: list[float] = vec(_nonneg(), length=3)  # kg·m², principal moments about
    # the payload's COM along the link-6 axes (a solid sphere of mass m, radius r: 0.4·m·r² each)
    link_mass_scale: float = field(metadata=_positive(max=10.0))  # -, on masses+inertias of links 2–6 (Δ)
    viscous_friction: list[float] = vec(_nonneg())  # N·m·s/rad, link side (B·G²)
    coulomb_friction: list[float] = vec(_nonneg())  # N·m, link side (Tc·|G|)
    coulomb_smoothing_velocity: float = field(metadata=_positive())  # rad/s, F_c·tanh(q̇/v_s)
    disturbance_amplitude: list[float] = vec(_nonneg())  # N·m, τ_d,i = A_i sin(2π f_i t + φ_i)
    disturbance_frequency: list[float] = vec(_nonneg(max=100.0))  # Hz
    disturbance_phase: list[float] = vec()  # rad

    @property
    def is_nominal(self) -> bool:
        return (
            self.payload_mass == 0.0
            and self.link_mass_scale == 1.0
            and not any(self.viscous_friction)
            and not any(self.coulomb_friction)
            and not any(self.disturbance_amplitude)
        )


@dataclass(frozen=True)
class ConditionsConfig:
    certain: UncertaintyConfig
    uncertain: UncertaintyConfig

    def get(self, name: str) -> UncertaintyConfig:
        return getattr(self, name)


@dataclass(frozen=True)
class BoundsConfig:
    """How the uncertainty bounds are computed from the uncertain condition (gains' input)."""

    design_condition: Literal["certain", "uncertain"]  # the condition whose λ the gains must cover
    horizon: float = field(metadata=_positive(max=3600.0))  # s, λ sampled over [0, horizon]: the
    # gains must not depend on how long one run lasts (a 2 s check uses the 10 s run's gains)
    gamma_margin: float = field(metadata={"min": 1.0})  # -, Γ = margin · max_t |λ| along the reference
    rate_margin: float = field(metadata={"min": 1.0})  # -, L = margin · max_t |λ̇|
    sample_period: float = field(metadata=_positive())  # s, reference sampling for the bounds


@dataclass(frozen=True)
class TsmcConfig:
    gain_margin: float = field(metadata={"min": 1.0})  # -, K_ω = margin · Γ (eq. 8: K_ω ≥ Γ)
    switching_gain: list[float] | None = vec(_nonneg())  # rad/s², explicit K_ω (null = by rule)


@dataclass(frozen=True)
class ObserverConfig:
    k: list[float] = vec(_positive(), length=3)  # -, Levant gains (k₁, k₂, k₃) of SPEC §4
    lipschitz: list[float] | None = vec(_positive())  # rad/s³, explicit L (null = from bounds)
    accuracy_factor: float = field(metadata=_positive())  # -, μ in δ = μ·L·Ts (residual |λ − λ̂|)


@dataclass(frozen=True)
class EsmcConfig:
    gain_margin: float = field(metadata={"min": 1.0})  # -, K_B = margin · δ (eq. 13: K_B ≥ ‖Δα‖)
    switching_gain: list[float] | None = vec(_nonneg())  # rad/s², explicit K_B (null = by rule)


@dataclass(frozen=True)
class HostsmcConfig:
    rule: Literal["eq27", "moreno_osorio"]  # which gain rule gives (K_C, K)
    gain_margin: float = field(metadata={"min": 1.0})  # -, safety factor on the rule's bounds
    root_gain: list[float] | None = vec(_nonneg())  # (rad/s)^½/s, explicit K_C (null = rule)
    integral_gain: list[float] | None = vec(_nonneg())  # rad/s³, explicit K (null = rule)


@dataclass(frozen=True)
class ComputedTorqueConfig:
    """SPEC §11's computed torque: K_p = ω², K_d = 2ζω with ζ = 1 (critically damped)."""

    bandwidth: list[float] = vec(_positive(max=1000.0))  # rad/s, ω per joint


@dataclass(frozen=True)
class BoundaryLayerConfig:
    """SPEC §11's boundary-layer SMC: TSMC's law with sat(S/φ)."""

    gain_margin: float = field(metadata={"min": 1.0})  # -, K_ω = margin · Γ (TSMC's rule, eq. 8)
    layer_width: float = field(metadata=_positive(max=1.0e6))  # -, φ_i = layer_width · K_ω,i · Ts
    # [rad/s]: in the layer S_{k+1} ≈ (1 − K_ω·Ts/φ) S_k, so ≥ 1 is a discrete loop without
    # overshoot; the width in e is φ/α


PLUGIN_SECTIONS = "plugins"  # the field of ControllersConfig holding registered plugins' sections
PLUGIN_FACTORS = "plugin_factors"  # the field of FactorsConfig holding their design factors


@dataclass(frozen=True)
class ControllersConfig:
    sliding_slope: list[float] = vec(_positive())  # 1/s, α shared by all three controllers
    torque_limit: list[float] | None = vec(_positive())  # N·m, |τ| clip (null = off, as in the paper)
    reaching_time: float | None = field(metadata=_positive())  # s, reach |S(0)| within (null = off)
    bounds: BoundsConfig
    tsmc: TsmcConfig
    observer: ObserverConfig
    esmc: EsmcConfig
    hostsmc: HostsmcConfig
    computed_torque: ComputedTorqueConfig
    boundary_layer: BoundaryLayerConfig
    # controllers.<name> of registered plugins (their own config dataclasses), written in the
    # file beside the built-ins' sections, not under this key
    plugins: dict[str, Any] = field(default_factory=dict, metadata={"extra": "controllers"})


@dataclass(frozen=True)
class RunConfig:
    controllers: list[str]  # registered controller names, the default set of `stsmc run`
    conditions: list[str]  # names from CONDITION_NAMES


@dataclass(frozen=True)
class ReportConfig:
    chattering_cutoff_hz: float = field(metadata=_positive())  # Hz, above it torque power is chatter
    reaching_band: float = field(metadata=_positive())  # rad/s, |S| within it counts as reached
    steady_state_from_s: float = field(metadata=_nonneg())  # s, start of the "steady-state" errors


FACTOR_DISTRIBUTIONS = ("fixed", "uniform", "log_uniform", "choice")


@dataclass(frozen=True)
class FactorSpec:
    """One factor of the scenario space (SPEC §7): a fixed value (a plain YAML value), or
    `{distribution: uniform | log_uniform, low: a, high: b}` or `{distribution: choice,
    values: [...]}`. What a value may be comes from the field's metadata: `choices` (allowed
    strings; `open_choices`: any string, checked against names defined elsewhere in the file
    by `validate_sweep`) or number bounds (`min`, `max`, `min_exclusive`)."""

    distribution: str  # one of FACTOR_DISTRIBUTIONS
    low: float | None = None  # uniform / log_uniform
    high: float | None = None
    values: tuple[Any, ...] = ()  # choice (in order), or (value,) when fixed

    @property
    def varies(self) -> bool:
        return self.distribution != "fixed"

    def value_at(self, u: float) -> Any:
        """The factor's value at a unit-cube coordinate u ∈ [0, 1) (ignored when fixed)."""
        if self.distribution == "fixed":
            return self.values[0]
        if self.distribution == "choice":
            return self.values[min(int(u * len(self.values)), len(self.values) - 1)]
        if self.distribution == "uniform":
            return self.low + u * (self.high - self.low)
        return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))

    @property
    def largest(self) -> Any:
        """The largest value the factor can take (numbers only)."""
        if self.distribution in ("uniform", "log_uniform"):
            return self.high
        return max(self.values)

    def to_json(self) -> Any:
        if self.distribution == "fixed":
            return self.values[0]
        if self.distribution == "choice":
            return {"distribution": "choice", "values": list(self.values)}
        return {"distribution": self.distribution, "low": self.low, "high": self.high}

    @classmethod
    def from_params(cls, data: Any, key: str, meta: dict[str, Any], src: str) -> FactorSpec:
        if not isinstance(data, dict):
            return cls("fixed", values=(cls._value(data, key, meta, src),))
        allowed = {"distribution", "low", "high", "values"}
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise ParamsError(f"{src}: unknown key '{key}.{unknown[0]}' (allowed: distribution, "
                              "low, high for uniform / log_uniform; distribution, values for choice)")
        distribution = data.get("distribution")
        if distribution not in FACTOR_DISTRIBUTIONS[1:]:
            raise ParamsError(f"{src}: {key}.distribution must be one of: uniform, log_uniform, "
                              f"choice; got {distribution!r}")
        if distribution == "choice":
            if set(data) != {"distribution", "values"}:
                raise ParamsError(f"{src}: {key}: a choice takes exactly 'values' (a list)")
            values = data["values"]
            if not isinstance(values, list) or not values:
                raise ParamsError(f"{src}: {key}.values must be a non-empty list, got {values!r}")
            if len(set(map(repr, values))) != len(values):
                raise ParamsError(f"{src}: {key}.values has repeated entries: {values!r}")
            return cls("choice", values=tuple(
                cls._value(v, f"{key}.values[{i}]", meta, src) for i, v in enumerate(values)))
        if "choices" in meta:
            raise ParamsError(f"{src}: {key} takes a fixed value or a choice, not a {distribution} range")
        if set(data) != {"distribution", "low", "high"}:
            raise ParamsError(f"{src}: {key}: a {distribution} range takes exactly 'low' and 'high'")
        low = cls._value(data["low"], f"{key}.low", meta, src)
        high = cls._value(data["high"], f"{key}.high", meta, src)
        if not low < high:
            raise ParamsError(f"{src}: {key}: the range is empty or inverted (low {low:g} must be "
                              f"< high {high:g}; for one value write it without a distribution)")
        if distribution == "log_uniform" and not low > 0:
            raise ParamsError(f"{src}: {key}: a log_uniform range must lie above 0, got low {low:g}")
        return cls(distribution, low=low, high=high)

    @staticmethod
    def _value(value: Any, key: str, meta: dict[str, Any], src: str) -> Any:
        if value is None and meta.get("nullable"):
            return None
        choices = meta.get("choices")
        if choices is not None:
            if meta.get("open_choices") and isinstance(value, str):
                return value  # names defined elsewhere in the file, checked by validate_sweep
            if value not in choices:
                raise ParamsError(f"{src}: {key} must be one of: {', '.join(choices)}; got {value!r}")
            return value
        return _check_number(value, key, meta, src, integer=False)


def factor(**meta: Any) -> Any:
    return field(metadata=meta)


REFERENCE_FAMILIES = ("sinusoid", "van_script", "setpoint")


@dataclass(frozen=True)
class FactorsConfig:
    """The paper's unknowns (SPEC §7) and three measurement/actuation factors. Scales are
    relative to this file's `conditions.uncertain` (whose friction is the toolbox's)."""

    initial_error: FactorSpec = factor(**_positive(max=1.0))  # rad, |q_i(0) − q_d,i(0)| on every
    # joint; signs per joint from the scenario's seed (flipped where q(0) would leave a limit)
    reference_family: FactorSpec = factor(choices=REFERENCE_FAMILIES)  # q_d's shape (method.md)
    amplitude_scale: FactorSpec = factor(**_nonneg(max=10.0))  # -, on the family's amplitudes
    reference_frequency: FactorSpec = factor(**_positive(max=5.0))  # Hz, of every moving joint
    payload_mass: FactorSpec = factor(**_nonneg(max=50.0))  # kg, at the flange
    payload_radius: FactorSpec = factor(**_nonneg(max=1.0))  # m, a solid sphere: I = 0.4·m·r²
    link_mass_scale: FactorSpec = factor(**_positive(max=10.0))  # -, links 2–6 masses+inertias
    friction_scale: FactorSpec = factor(**_nonneg(max=10.0))  # -, on viscous and Coulomb friction
    coulomb_smoothing_velocity: FactorSpec = factor(**_positive(max=10.0))  # rad/s, v_s in tanh
    disturbance_scale: FactorSpec = factor(**_nonneg(max=100.0))  # -, on τ_d's amplitudes
    control_period: FactorSpec = factor(**_positive(max=0.1))  # s, Ts
    noise_std: FactorSpec = factor(**_nonneg(max=1.0))  # rad, σ of the noise on measured q
    quantization: FactorSpec = factor(choices=("none", "encoder"))  # measured q (encoder counts:
    # simulation.measurement.encoder_counts)
    torque_limit: FactorSpec = factor(choices=("none",), open_choices=True)  # "none" or a name
    # from sweep.torque_limit_sets
    # --- design factors (SPEC §9): the designer's choices above the rules' lower bounds; each
    # replaces its `controllers` key in a scenario (a fixed value: the same for every scenario)
    sliding_slope: FactorSpec = factor(**_positive(max=1000.0))  # 1/s, α of every joint (all three)
    gamma_margin: FactorSpec = factor(min=1.0, max=100.0)  # -, controllers.bounds.gamma_margin
    rate_margin: FactorSpec = factor(min=1.0, max=100.0)  # -, controllers.bounds.rate_margin
    tsmc_gain_margin: FactorSpec = factor(min=1.0, max=1000.0)  # -, K_ω = m·Γ
    esmc_gain_margin: FactorSpec = factor(min=1.0, max=1000.0)  # -, K_B = m·δ
    hostsmc_gain_margin: FactorSpec = factor(min=1.0, max=1000.0)  # -, on the rule's bound
    observer_accuracy: FactorSpec = factor(**_positive(max=1000.0))  # -, μ in δ = μ·L·Ts
    hostsmc_rule: FactorSpec = factor(choices=("eq27", "moreno_osorio"))  # (K_C, K) rule
    reaching_time: FactorSpec = factor(**_positive(max=3600.0), nullable=True)  # s, or null: none
    computed_torque_bandwidth: FactorSpec = factor(**_positive(max=1000.0))  # rad/s, ω (SPEC §11)
    boundary_layer_gain_margin: FactorSpec = factor(min=1.0, max=1000.0)  # -, K_ω = m·Γ
    boundary_layer_width: FactorSpec = factor(**_positive(max=1.0e6))  # -, φ = w·K_ω·Ts
    # design factors of registered plugins (their spec's design_factors), written in the file
    # beside these, not under this key
    plugin_factors: dict[str, FactorSpec] = field(default_factory=dict,
                                                  metadata={"extra": "factors"})

    def names(self) -> list[str]:
        """Every factor's name, the built-in ones in the file's order, then the plugins'."""
        return [f.name for f in dataclasses.fields(self) if f.name != PLUGIN_FACTORS] + list(
            self.plugin_factors)

    def spec(self, name: str) -> FactorSpec:
        return self.plugin_factors[name] if name in self.plugin_factors else getattr(self, name)


@dataclass(frozen=True)
class TorqueLimitSet:
    name: str  # how the torque_limit factor names it
    limits: list[float] = vec(_positive())  # N·m, |τ_i| ≤ limit_i
    citation: str  # where the numbers come from


@dataclass(frozen=True)
class SweepConfig:
    """The scenario space of `stsmc sweep` (SPEC §7): scenario i is a function of (seed, i)."""

    seed: int = field(metadata={"min": 0})  # -, scrambles the Sobol sequence; SeedSequence(seed, i)
    scenarios: int = field(metadata={"min": 1, "max": 1_000_000})  # -, N
    duration: float = field(metadata=_positive(max=3600.0))  # s, simulated time of each run
    controllers: list[str]  # registered controller names: each scenario runs all of them …
    conditions: list[str]  # … in each of these conditions (paired)
    torque_limit_sets: list[TorqueLimitSet]  # named per-joint limits the torque_limit factor picks
    factors: FactorsConfig


@dataclass(frozen=True)
class TuneConfig:
    """`stsmc tune` (SPEC §9): for each setup, each controller's own design factors (their
    ranges: `sweep.factors`) searched with the same budget, sampler and objectives."""

    seed: int = field(metadata={"min": 0})  # -, seeds every search (with its setup, controller, batch)
    trials: int = field(metadata={"min": 1, "max": 100_000})  # -, T per controller and setup
    batch: int = field(metadata={"min": 1, "max": 10_000})  # -, trials asked together, then told
    # in trial order: the trials are the same for any number of workers
    duration: float = field(metadata=_positive(max=3600.0))  # s, simulated time of every run
    default_setup: bool  # -, tune on the parameter file's own setup too
    scenarios: list[int] = field(metadata={"min": 0})  # -, sweep scenario indices (their setups)
    controllers: list[str]  # registered controller names


@dataclass(frozen=True)
class CalibrateConfig:
    """`stsmc calibrate` (SPEC §10): a seeded search over the sweep's factors (their ranges:
    `sweep.factors`) and the initial error's direction for the setup nearest the paper's
    Tables 1–2."""

    seed: int = field(metadata={"min": 0})  # -, seeds the sampler (with the batch), the
    # measurement noise of every trial (one realisation for all) and the samples around the best
    trials: int = field(metadata={"min": 1, "max": 100_000})  # -, T: setups the search
    # evaluates, the warm start included
    batch: int = field(metadata={"min": 1, "max": 10_000})  # -, trials asked together, then
    # told in trial order (CMA-ES: its population): the same trials for any number of workers
    sampler: Literal["tpe", "cmaes"]  # -, Optuna's TPE or CMA-ES
    duration: float = field(metadata=_positive(max=3600.0))  # s, simulated time of every run
    warm_start: int = field(metadata={"min": 0, "max": 10_000})  # -, the sweep's nearest
    # setups to the paper, evaluated first (0: none; needs the sweep's runs.parquet)
    cmaes_sigma: float = field(metadata=_positive(max=1.0))  # -, CMA-ES's initial step in
    # the unit cube of the factors (around the best warm-start setup)
    fixed: dict[str, Any]  # factor → value held, not searched (e.g. control_period: 0.001)
    near_distance: float = field(metadata=_positive())  # -, the claims near the paper: over
    # every evaluated setup within this distance of Tables 1–2
    around: int = field(metadata={"min": 0, "max": 100_000})  # -, setups sampled around the
    # best (a Sobol sample in a box of the unit cube), for the claims there
    around_radius: float = field(metadata=_positive(max=0.5))  # -, the box's half-width in
    # the unit cube of every searched factor


@dataclass(frozen=True)
class Params:
    run: RunConfig
    simulation: SimulationConfig
    reference: ReferenceConfig
    conditions: ConditionsConfig
    controllers: ControllersConfig
    report: ReportConfig
    sweep: SweepConfig
    tune: TuneConfig
    calibrate: CalibrateConfig
    source: str = field(default="", compare=False)  # the file it came from (for messages)

    def to_dict(self) -> dict[str, Any]:
        """The parameters as the YAML file writes them (loads back to an equal Params)."""
        data = dataclasses.asdict(self)
        data.pop("source")
        factors = self.sweep.factors
        data["sweep"]["factors"] = {name: factors.spec(name).to_json() for name in factors.names()}
        data["controllers"].update(data["controllers"].pop(PLUGIN_SECTIONS))
        return data

    def simulation_dict(self) -> dict[str, Any]:
        """The sections every simulation reads (and DVC's simulate stages declare): one run's
        log depends on exactly these, not on `run` (which runs to start) or `report`.
        Gains are designed jointly for the three controllers from shared bounds, so a run
        reads the whole `controllers` section."""
        data = self.to_dict()
        return {key: data[key] for key in SIMULATION_SECTIONS}

    def hash(self) -> str:
        """sha256 of the simulation sections (canonical JSON), first 16 hex digits."""
        blob = json.dumps(self.simulation_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def replace(self, **sections: Any) -> Params:
        return dataclasses.replace(self, **sections)


# ----------------------------------------------------------------------------- loading


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    if origin in (list,):
        return "a list"
    return getattr(tp, "__name__", str(tp))


def _check_number(value: Any, key: str, meta: dict[str, Any], src: str, *, integer: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        kind = "an integer" if integer else "a number"
        raise ParamsError(f"{src}: {key} must be {kind}, got {value!r}")
    if integer and not isinstance(value, int):
        raise ParamsError(f"{src}: {key} must be an integer, got {value!r}")
    if not math.isfinite(value):
        raise ParamsError(f"{src}: {key} must be finite, got {value!r}")
    lo, hi = meta.get("min"), meta.get("max")
    if lo is not None:
        if meta.get("min_exclusive") and not value > lo:
            raise ParamsError(f"{src}: {key} must be > {lo:g}, got {value!r}")
        if not value >= lo:
            raise ParamsError(f"{src}: {key} must be ≥ {lo:g}, got {value!r}")
    if hi is not None and not value <= hi:
        raise ParamsError(f"{src}: {key} must be ≤ {hi:g}, got {value!r}")
    return int(value) if integer else float(value)


def _convert(value: Any, tp: Any, key: str, meta: dict[str, Any], src: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _convert(value, inner, key, meta, src)
    if origin is Literal:
        if value not in args:
            allowed = ", ".join(str(a) for a in args)
            raise ParamsError(f"{src}: {key} must be one of: {allowed}; got {value!r}")
        return value
    if hasattr(tp, "from_params"):  # a type that parses itself (FactorSpec)
        return tp.from_params(value, key, meta, src)
    if dataclasses.is_dataclass(tp):
        return _build(tp, value, key, src)
    if origin is dict:  # a mapping of names to plain values, checked by the section's user
        if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
            raise ParamsError(f"{src}: {key} must be a mapping of names to values, got {value!r}")
        return dict(value)
    if origin is list:
        (item,) = args
        if not isinstance(value, list):
            raise ParamsError(f"{src}: {key} must be a list, got {value!r}")
        length = meta.get("length")
        if length is not None and len(value) != length:
            raise ParamsError(f"{src}: {key} must have {length} entries, got {len(value)}")
        return [_convert(v, item, f"{key}[{i}]", meta, src) for i, v in enumerate(value)]
    if tp is float:
        return _check_number(value, key, meta, src, integer=False)
    if tp is int:
        return _check_number(value, key, meta, src, integer=True)
    if tp is bool:
        if not isinstance(value, bool):
            raise ParamsError(f"{src}: {key} must be true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ParamsError(f"{src}: {key} must be a string, got {value!r}")
        return value
    raise TypeError(f"unsupported parameter type {tp!r} at {key}")  # a bug in this module


def _extra_sections(kind: str, data: dict[str, Any], known: set[str], prefix: str,
                    src: str) -> tuple[dict[str, Any], list[str]]:
    """The keys of `data` beyond the dataclass's own that belong to registered plugins — their
    `controllers.<name>` sections (kind "controllers") or design factors (kind "factors") —
    parsed, and the names a key there may take."""
    from stsmc.pipeline.controllers import registry

    extra: dict[str, Any] = {}
    if kind == "controllers":
        allowed = list(registry.plugin_names())
        for name in allowed:
            if name in data:
                spec = registry.get_spec(name, f"{src}: {prefix}.{name}")
                extra[name] = plugin_config(spec, data[name], f"{prefix}.{name}", src)
        return extra, allowed
    factors = registry.plugin_design_factors()
    for name, (_, _, meta) in factors.items():
        if name in data:
            extra[name] = FactorSpec.from_params(data[name], f"{prefix}.{name}", meta, src)
    return extra, list(factors)


def plugin_config(spec: Any, data: Any, key: str, src: str) -> Any:
    """A plugin's `controllers.<name>` section as its config dataclass, checked like every other
    section (one-line ParamsError); a field with a default may be left out, and the section
    itself (None) when every field has one."""
    if spec.config is None:
        if data not in (None, {}):
            raise ParamsError(f"{src}: {key}: controller '{spec.name}' takes no parameters")
        return None
    return _build(spec.config, {} if data is None else data, key, src, defaults=True)


def _build(cls: type, data: Any, prefix: str, src: str, *, defaults: bool = False) -> Any:
    where = prefix or "the top level"
    if not isinstance(data, dict):
        raise ParamsError(f"{src}: {where} must be a mapping of keys, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.name != "source"}
    extra_field = next((f for f in fields.values() if "extra" in f.metadata), None)
    kwargs = {}
    allowed = list(fields)
    known = set(fields)
    if extra_field is not None:
        del fields[extra_field.name]
        known.discard(extra_field.name)
        kwargs[extra_field.name], more = _extra_sections(
            extra_field.metadata["extra"], data, known, prefix, src)
        allowed = [name for name in allowed if name != extra_field.name] + more
        known |= set(kwargs[extra_field.name])
    unknown = sorted(set(data) - known)
    if unknown:
        key = f"{prefix}.{unknown[0]}" if prefix else unknown[0]
        raise ParamsError(f"{src}: unknown key '{key}' (allowed in {where}: {', '.join(allowed)})")
    for name, f in fields.items():
        key = f"{prefix}.{name}" if prefix else name
        if name not in data:
            if defaults and f.default is not dataclasses.MISSING:
                kwargs[name] = f.default
                continue
            if defaults and f.default_factory is not dataclasses.MISSING:
                kwargs[name] = f.default_factory()
                continue
            raise ParamsError(f"{src}: missing key '{key}'")
        kwargs[name] = _convert(data[name], hints[name], key, dict(f.metadata), src)
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:  # a plugin config's own __post_init__ checks
        if isinstance(exc, ParamsError):
            raise
        raise ParamsError(f"{src}: {where}: {exc}") from None


def params_from_dict(data: Any, *, source: str = "<params>") -> Params:
    params = _build(Params, data, "", source)
    params = dataclasses.replace(params, source=source)
    validate(params)
    return params


def with_values(params: Params, values: dict[str, Any], options: str) -> Params:
    """`params` with dotted keys replaced (`{"simulation.duration": 2.0}`), checked like the
    file; a problem names the file and `options`, the command-line options that asked."""
    data = params.to_dict()
    for dotted, value in values.items():
        *parents, last = dotted.split(".")
        node = data
        for part in parents:
            node = node[part]
        node[last] = value
    source = f"{params.source or '<params>'} with {options}"
    return dataclasses.replace(params_from_dict(data, source=source), source=params.source)


def with_duration(params: Params, duration: float) -> Params:
    """`params` with simulation.duration replaced (e.g. by --duration), checked like the file."""
    return with_values(params, {"simulation.duration": duration}, f"--duration {duration:g}")


def load_params(path: str | Path) -> Params:
    """Read and check a parameter file; every problem is a one-line `ParamsError`."""
    path = Path(path)
    if not path.exists():
        raise ParamsError(f"{path}: parameter file not found")
    if path.is_dir():
        raise ParamsError(f"{path}: is a folder, expected a YAML parameter file")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise ParamsError(f"{path}: malformed YAML{where}: {problem}") from None
    except UnicodeDecodeError:
        raise ParamsError(f"{path}: not a text file") from None
    if data is None:
        raise ParamsError(f"{path}: the file is empty")
    return params_from_dict(data, source=str(path))


def check_names(kind: str, names: list[str], allowed: tuple[str, ...], src: str) -> list[str]:
    word = "registered" if kind == "controller" else "allowed"
    if not names:
        raise ParamsError(f"{src}: the {kind} list is empty ({word}: {', '.join(allowed)})")
    for name in names:
        if name not in allowed:
            raise ParamsError(f"{src}: unknown {kind} '{name}' ({word}: {', '.join(allowed)})")
    # keep the canonical order and drop repeats, so a run set does not depend on typing order
    return [a for a in allowed if a in names]


def validate(params: Params) -> None:
    """Cross-field checks that a single field's type and range cannot express."""
    from stsmc.pipeline.controllers.registry import controller_names

    src = params.source or "<params>"
    check_names("controller", params.run.controllers, controller_names(), src + ": run.controllers")
    check_names("condition", params.run.conditions, CONDITION_NAMES, src + ": run.conditions")
    sim = params.simulation
    if sim.error_control and sim.integrator == "runge_kutta2":
        raise ParamsError(
            f"{src}: simulation.error_control: Drake's runge_kutta2 has no error estimate; "
            "use false, or runge_kutta3 / runge_kutta5 / radau3 / implicit_euler"
        )
    if sim.duration < 2 * sim.control_period:
        raise ParamsError(
            f"{src}: simulation.duration ({sim.duration:g} s) must cover at least two control "
            f"periods (simulation.control_period = {sim.control_period:g} s)"
        )
    if params.conditions.certain.is_nominal is False:
        raise ParamsError(
            f"{src}: conditions.certain must be the nominal plant (no payload, scale 1, "
            "no friction, no disturbance): the paper's certain condition has λ = 0"
        )
    from stsmc.pipeline.reference import check_reference_within_limits

    check_reference_within_limits(params.reference, duration=sim.duration, source=src)
    validate_sweep(params)


def validate_sweep(params: Params) -> None:
    """The sweep section's cross-field checks; the scenario space's own (joint limits of every
    family at the largest amplitude and initial error) are in stsmc.pipeline.studies.scenarios."""
    from stsmc.pipeline.controllers.registry import controller_names

    src = params.source or "<params>"
    sweep = params.sweep
    check_names("controller", sweep.controllers, controller_names(), src + ": sweep.controllers")
    check_names("condition", sweep.conditions, CONDITION_NAMES, src + ": sweep.conditions")
    names = [s.name for s in sweep.torque_limit_sets]
    if "none" in names or len(set(names)) != len(names):
        raise ParamsError(f"{src}: sweep.torque_limit_sets: names must be unique and not 'none'")
    for value in sweep.factors.torque_limit.values:
        if value != "none" and value not in names:
            raise ParamsError(f"{src}: sweep.factors.torque_limit: unknown set {value!r} "
                              f"(allowed: none, {', '.join(names) or 'no sets defined'})")
    from stsmc.pipeline.studies.scenarios import check_scenario_space

    check_scenario_space(params, source=src)
    tune = params.tune
    check_names("controller", tune.controllers, controller_names(), src + ": tune.controllers")
    from stsmc.pipeline.controllers.registry import is_plugin
    from stsmc.pipeline.design import controller_config

    for name in dict.fromkeys([*params.run.controllers, *sweep.controllers, *tune.controllers]):
        if is_plugin(name):  # its section (or its defaults) must make a config: one line if not
            controller_config(params, name)
    if not (tune.default_setup or tune.scenarios):
        raise ParamsError(f"{src}: tune: no setup to tune on (default_setup is false and "
                          "scenarios is empty)")
    validate_calibrate(params)


def validate_calibrate(params: Params) -> None:
    """calibrate.fixed names factors that the sweep varies, each with a value in its range."""
    src = params.source or "<params>"
    factors = params.sweep.factors
    names = factors.names()
    for name, value in params.calibrate.fixed.items():
        where = f"{src}: calibrate.fixed.{name}"
        if name not in names:
            raise ParamsError(f"{where}: unknown factor (allowed: {', '.join(names)})")
        spec = factors.spec(name)
        if not spec.varies:
            raise ParamsError(f"{where}: the sweep holds this factor fixed already")
        if spec.distribution == "choice":
            if value not in spec.values:
                raise ParamsError(f"{where}: {value!r} is not one of "
                                  f"{', '.join(str(v) for v in spec.values)}")
        elif (isinstance(value, bool) or not isinstance(value, int | float)
              or not spec.low <= value <= spec.high):
            raise ParamsError(f"{where}: {value!r} is not a number in [{spec.low:g}, {spec.high:g}]")

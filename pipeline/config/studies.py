"""The sections of the studies over many runs: `sweep` (the scenario space: its factors, each a
`FactorSpec`, and the torque-limit sets), `tune`, `calibrate` and `infer`."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Literal

from stsmc.pipeline.config.base import (
    ParamsError,
    check_number,
    nonnegative,
    optional,
    strictly_positive,
    vec,
)

PLUGIN_FACTORS = "plugin_factors"  # the field of FactorsConfig holding registered plugins' design factors


FACTOR_DISTRIBUTIONS = ("fixed", "uniform", "log_uniform", "choice")


@dataclass(frozen=True)
class FactorSpec:
    """One factor of the scenario space (method §7): a fixed value (a plain YAML value), or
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

    @property
    def smallest(self) -> Any:
        """The smallest value the factor can take (numbers only)."""
        if self.distribution in ("uniform", "log_uniform"):
            return self.low
        return min(self.values)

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
        if "choices" in meta or meta.get("integer"):
            raise ParamsError(f"{src}: {key} takes a fixed value or a choice, not a {distribution} range")
        if set(data) != {"distribution", "low", "high"}:
            raise ParamsError(f"{src}: {key}: a {distribution} range takes exactly 'low' and 'high'")
        low = cls._value(data["low"], f"{key}.low", meta, src)
        high = cls._value(data["high"], f"{key}.high", meta, src)
        if low is None or high is None:
            raise ParamsError(f"{src}: {key}: a {distribution} range takes numbers (null only as "
                              "a fixed value or in a choice)")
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
        return check_number(value, key, meta, src, integer=bool(meta.get("integer")))


def factor(**meta: Any) -> Any:
    return field(metadata=meta)


def optional_factor(**meta: Any) -> Any:
    """A factor added after the committed studies: absent from a file, it is None and is no
    factor at all (not in `FactorsConfig.names()`, the canonical dict or any hash), and the
    scenario keeps the parameter file's own value of what it would set."""
    return field(default=None, metadata={**meta, "neutral": None})


REFERENCE_FAMILIES = ("sinusoid", "van_script", "setpoint")


@dataclass(frozen=True)
class FactorsConfig:
    """The paper's unknowns (method §7) and three measurement/actuation factors. Scales are
    relative to this file's `conditions.uncertain` (whose friction is the toolbox's)."""

    initial_error: FactorSpec = factor(**strictly_positive(max=1.0))  # rad, |q_i(0) − q_d,i(0)| on every
    # joint; signs per joint from the scenario's seed (flipped where q(0) would leave a limit)
    reference_family: FactorSpec = factor(choices=REFERENCE_FAMILIES)  # q_d's shape (method.md)
    amplitude_scale: FactorSpec = factor(**nonnegative(max=10.0))  # -, on the family's amplitudes
    reference_frequency: FactorSpec = factor(**strictly_positive(max=5.0))  # Hz, of every moving joint
    payload_mass: FactorSpec = factor(**nonnegative(max=50.0))  # kg, at the flange
    payload_radius: FactorSpec = factor(**nonnegative(max=1.0))  # m, a solid sphere: I = 0.4·m·r²
    link_mass_scale: FactorSpec = factor(**strictly_positive(max=10.0))  # -, links 2–6 masses+inertias
    friction_scale: FactorSpec = factor(**nonnegative(max=10.0))  # -, on viscous and Coulomb friction
    coulomb_smoothing_velocity: FactorSpec = factor(**strictly_positive(max=10.0))  # rad/s, v_s in tanh
    disturbance_scale: FactorSpec = factor(**nonnegative(max=100.0))  # -, on τ_d's amplitudes
    control_period: FactorSpec = factor(**strictly_positive(max=0.1))  # s, Ts
    noise_std: FactorSpec = factor(**nonnegative(max=1.0))  # rad, σ of the noise on measured q
    quantization: FactorSpec = factor(choices=("none", "encoder"))  # measured q (encoder counts:
    # simulation.measurement.encoder_counts)
    torque_limit: FactorSpec = factor(choices=("none",), open_choices=True)  # "none" or a name
    # from sweep.torque_limit_sets
    # --- design factors (method §9): the designer's choices above the rules' lower bounds; each
    # replaces its `controllers` key in a scenario (a fixed value: the same for every scenario)
    sliding_slope: FactorSpec = factor(**strictly_positive(max=1000.0))  # 1/s, α of every joint (all three)
    gamma_margin: FactorSpec = factor(min=1.0, max=100.0)  # -, controllers.bounds.gamma_margin
    rate_margin: FactorSpec = factor(min=1.0, max=100.0)  # -, controllers.bounds.rate_margin
    tsmc_gain_margin: FactorSpec = factor(min=1.0, max=1000.0)  # -, K_ω = m·Γ
    esmc_gain_margin: FactorSpec = factor(min=1.0, max=1000.0)  # -, K_B = m·δ
    hostsmc_gain_margin: FactorSpec = factor(min=1.0, max=1000.0)  # -, on the rule's bound
    observer_accuracy: FactorSpec = factor(**strictly_positive(max=1000.0))  # -, μ in δ = μ·L·Ts
    hostsmc_rule: FactorSpec = factor(choices=("eq27", "moreno_osorio"))  # (K_C, K) rule
    reaching_time: FactorSpec = factor(**strictly_positive(max=3600.0), nullable=True)  # s, or null: none
    computed_torque_bandwidth: FactorSpec = factor(**strictly_positive(max=1000.0))  # rad/s, ω (method §11)
    boundary_layer_gain_margin: FactorSpec = factor(min=1.0, max=1000.0)  # -, K_ω = m·Γ
    boundary_layer_width: FactorSpec = factor(**strictly_positive(max=1.0e6))  # -, φ = w·K_ω·Ts
    # --- the mechanisms of method §13, optional (`optional_factor`: absent = no factor, the
    # parameter file's own value). Setup factors:
    duration: FactorSpec | None = optional_factor(**strictly_positive(max=3600.0))  # s, simulated
    # time of each run (simulation.duration; absent: sweep.duration); a run longer than
    # controllers.bounds.horizon stretches the bounds' horizon to it, a shorter one keeps it
    computation_delay: FactorSpec | None = optional_factor(min=0, max=2, integer=True)  # samples,
    # simulation.computation_delay (whole samples: a fixed value or a choice)
    actuator_lag: FactorSpec | None = optional_factor(**nonnegative(max=0.1))  # s, T of
    # simulation.actuator_lag; a drawn T below simulation.MIN_ACTUATOR_LAG is no lag (0)
    # design factors: each controller's own α (null: the shared `sliding_slope`)
    tsmc_sliding_slope: FactorSpec | None = optional_factor(**strictly_positive(max=1000.0), nullable=True)  # 1/s
    esmc_sliding_slope: FactorSpec | None = optional_factor(**strictly_positive(max=1000.0), nullable=True)  # 1/s
    hostsmc_sliding_slope: FactorSpec | None = optional_factor(**strictly_positive(max=1000.0), nullable=True)  # 1/s
    # design factors of registered plugins (their spec's design_factors), written in the file
    # beside these, not under this key
    plugin_factors: dict[str, FactorSpec] = field(default_factory=dict,
                                                  metadata={"extra": "factors"})

    def names(self) -> list[str]:
        """Every factor's name, the built-in ones in the file's order, then the plugins'; an
        optional factor the file leaves out (None) is not a factor."""
        return [f.name for f in dataclasses.fields(self)
                if f.name != PLUGIN_FACTORS and getattr(self, f.name) is not None] + list(
            self.plugin_factors)

    def spec(self, name: str) -> FactorSpec:
        return self.plugin_factors[name] if name in self.plugin_factors else getattr(self, name)


@dataclass(frozen=True)
class TorqueLimitSet:
    name: str  # how the torque_limit factor names it
    limits: list[float] = vec(strictly_positive())  # N·m, |τ_i| ≤ limit_i
    citation: str  # where the numbers come from


@dataclass(frozen=True)
class SweepConfig:
    """The scenario space of `stsmc sweep` (method §7): scenario i is a function of (seed, i)."""

    seed: int = field(metadata={"min": 0})  # -, scrambles the Sobol sequence; SeedSequence(seed, i)
    scenarios: int = field(metadata={"min": 1, "max": 1_000_000})  # -, N
    duration: float = field(metadata=strictly_positive(max=3600.0))  # s, simulated time of each run
    controllers: list[str]  # registered controller names: each scenario runs all of them …
    conditions: list[str]  # … in each of these conditions (paired)
    torque_limit_sets: list[TorqueLimitSet]  # named per-joint limits the torque_limit factor picks
    factors: FactorsConfig


@dataclass(frozen=True)
class TuneConfig:
    """`stsmc tune` (method §9): for each setup, each controller's own design factors (their
    ranges: `sweep.factors`) searched with the same budget, sampler and objectives."""

    seed: int = field(metadata={"min": 0})  # -, seeds every search (with its setup, controller, batch)
    trials: int = field(metadata={"min": 1, "max": 100_000})  # -, T per controller and setup
    batch: int = field(metadata={"min": 1, "max": 10_000})  # -, trials asked together, then told
    # in trial order: the trials are the same for any number of workers
    duration: float = field(metadata=strictly_positive(max=3600.0))  # s, simulated time of every run
    default_setup: bool  # -, tune on the parameter file's own setup too
    scenarios: list[int] = field(metadata={"min": 0})  # -, sweep scenario indices (their setups)
    controllers: list[str]  # registered controller names


@dataclass(frozen=True)
class CalibrateConfig:
    """`stsmc calibrate` (method §10): a seeded search over the sweep's factors (their ranges:
    `sweep.factors`) and the initial error's direction for the setup nearest the paper's
    Tables 1–2."""

    seed: int = field(metadata={"min": 0})  # -, seeds the sampler (with the batch), the
    # measurement noise of every trial (one realisation for all) and the samples around the best
    trials: int = field(metadata={"min": 1, "max": 100_000})  # -, T: setups the search
    # evaluates, the warm start included
    batch: int = field(metadata={"min": 1, "max": 10_000})  # -, trials asked together, then
    # told in trial order (CMA-ES: its population): the same trials for any number of workers
    sampler: Literal["tpe", "cmaes"]  # -, Optuna's TPE or CMA-ES
    duration: float = field(metadata=strictly_positive(max=3600.0))  # s, simulated time of every run
    warm_start: int = field(metadata={"min": 0, "max": 10_000})  # -, the sweep's nearest
    # setups to the paper, evaluated first (0: none; needs the sweep's runs.parquet)
    cmaes_sigma: float = field(metadata=strictly_positive(max=1.0))  # -, CMA-ES's initial step in
    # the unit cube of the factors (around the best warm-start setup)
    fixed: dict[str, Any]  # factor → value held, not searched (e.g. control_period: 0.001)
    near_distance: float = field(metadata=strictly_positive())  # -, the claims near the paper: over
    # every evaluated setup within this distance of Tables 1–2
    around: int = field(metadata={"min": 0, "max": 100_000})  # -, setups sampled around the
    # best (a Sobol sample in a box of the unit cube), for the claims there
    around_radius: float = field(metadata=strictly_positive(max=0.5))  # -, the box's half-width in
    # the unit cube of every searched factor
    space: Literal["sweep", "infer"] = "sweep"  # -, the searched space: the sweep's factors, or
    # the inference's (each factor replaced by its infer.priors entry: method §13's mechanisms)


@dataclass(frozen=True)
class InferConfig:
    """`stsmc infer` (method §13): ABC-SMC over the scenario space. The prior is the distribution of
    every factor the sweep varies (`sweep.factors`, each replaced by its `priors` entry if it has
    one) and the initial error's direction per joint (½ each sign); the discrepancy is the
    distance to Tables 1–2 (method §10) of a setup's six paired runs."""

    seed: int = field(metadata={"min": 0})  # -, seeds each generation's proposals (with the
    # generation's index) and the baselines' design factors on the posterior's setups
    population: int = field(metadata={"min": 1, "max": 100_000})  # -, setups accepted per
    # generation (particles)
    max_generations: int = field(metadata={"min": 1, "max": 1000})  # -, generations at most
    # (generation 0 is the prior's finished setups)
    budget_runs: int = field(metadata={"min": 6})  # runs, at most this many simulated runs for
    # the search, 6 per setup (a generation that would exceed it is abandoned, not stored)
    minimum_epsilon: float = field(metadata=nonnegative())  # -, stop once a generation's ε (a
    # distance) is at or below this
    epsilon_drop: float = field(metadata={"min": 0.0, "max": 1.0})  # -, "ε stops falling": stop
    # when the next generation's ε would be less than this fraction below the last one's
    epsilon_quantile: float = field(metadata=strictly_positive(max=1.0))  # -, the next generation's ε:
    # this weighted quantile of the last one's distances (0.5: the median, pyabc's default)
    duration: float = field(metadata=strictly_positive(max=3600.0))  # s, simulated time of every run
    fixed: dict[str, Any]  # factor → value held, not inferred (e.g. reference_family: sinusoid)
    priors: dict[str, Any]  # factor → its prior, replacing sweep.factors' distribution (a
    # uniform / log_uniform range or a choice, in the factor's units: e.g. a wider range)
    versus: list[str]  # controllers beside the paper's three run on the posterior's setups, for
    # HOSTSMC against them (4 runs per particle, outside budget_runs; [] for none)
    move_sweeps: int = optional(0, min=0, max=10_000)  # -, resample-move of the final population
    # (ABC-MCMC at its ε, method §13): sweeps of every copy at most (0: none)
    move_share: float = optional(1.0, min=0.0, max=1.0)  # -, the moves stop once this share of
    # the copies has moved at least once
    move_step: float = optional(0.0, min=0.0, max=10.0)  # -, the random walk's step: this × the
    # Cholesky factor of the population's weighted covariance (2.38/√d: the Gaussian optimum)

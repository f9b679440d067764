"""Resolve every controller gain from the parameter file (method §4).

Bounds come from the model and the design condition's ingredients (λ along the reference,
`stsmc.pipeline.control.gains.uncertainty_along_reference`), the rules from the paper's equations
(`design_gains`); an explicit value in `params.yaml` replaces a rule's value and says so.
The same gains serve both conditions: the paper designs its controllers once, for the
uncertain robot, and runs them on the certain one too.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stsmc.pipeline.config import Params, ParamsError, plugin_config
from stsmc.pipeline.config.controllers import OWN_SLOPE_CONTROLLERS
from stsmc.pipeline.control.gains import (
    UncertaintyBounds,
    boundary_layer_width,
    computed_torque_gains,
    design_gains,
    tsmc_switching_gain,
    uncertainty_along_reference,
)
from stsmc.pipeline.control.reference import Reference
from stsmc.pipeline.runtime.recent import Recent


def controller_config(params: Params, name: str) -> Any:
    """A plugin's config (its controllers.<name> section, or its defaults when the file has no
    section); ParamsError (one line) if it cannot be made."""
    from stsmc.pipeline.control.registry import get_spec

    spec = get_spec(name, f"{params.source or '<params>'}: controllers.{name}")
    if name in params.controllers.plugins:
        return params.controllers.plugins[name]
    return plugin_config(spec, None, f"controllers.{name}", params.source or "<params>")


def controllers_section(params: Params) -> dict[str, Any]:
    """The `controllers` section as a dict, with every registered plugin's config (its
    defaults where the file has none; plugins whose config cannot be made are left out)."""
    import dataclasses

    from stsmc.pipeline.control.registry import plugin_names

    data = params.to_dict()["controllers"]
    for name in plugin_names():
        if name in data:
            continue
        try:
            config = controller_config(params, name)
        except ParamsError:
            continue
        data[name] = {} if config is None else dataclasses.asdict(config)
    return data


LAMBDA_CACHE_SIZE = 8  # λ along the reference of the last few setups, per process


def uncertainty_bounds(params: Params) -> tuple[UncertaintyBounds, np.ndarray, np.ndarray]:
    """(bounds, times, λ samples) of the design condition along the reference."""
    cfg = params.controllers.bounds
    times = _bound_times(cfg)
    if times.size < 3:
        raise ParamsError(
            f"{params.source}: controllers.bounds.sample_period ({cfg.sample_period:g} s) leaves fewer "
            "than 3 samples in controllers.bounds.horizon"
        )
    lam = _lambda_along_reference(params)
    bounds = UncertaintyBounds.from_samples(
        lam, times, gamma_margin=cfg.gamma_margin, rate_margin=cfg.rate_margin
    )
    return bounds, times, lam


def _bound_times(cfg: Any) -> np.ndarray:
    """The sample times [s] of λ along the reference: every sample_period over [0, horizon]."""
    return np.arange(0.0, cfg.horizon + 0.5 * cfg.sample_period, cfg.sample_period)


_lambda_cache: Recent[np.ndarray] = Recent(LAMBDA_CACHE_SIZE)


def _lambda_along_reference(params: Params) -> np.ndarray:
    """λ samples of the design condition along the reference, computed once per process for
    the same reference, design condition, horizon and sample period: a tune study designs the
    gains of every trial on its setup from the same λ (only the margins differ), ≈ 1 s each."""
    import json

    from stsmc.pipeline.sim.run import JointForces, compiled_model, plant_variation

    cfg = params.controllers.bounds
    condition = params.conditions.get(cfg.design_condition)
    data = params.to_dict()
    key = json.dumps([data["reference"], data["conditions"][cfg.design_condition], cfg.horizon,
                      cfg.sample_period], sort_keys=True)

    def compute() -> np.ndarray:
        forces = JointForces(condition)
        lam = uncertainty_along_reference(
            compiled_model(),
            compiled_model(plant_variation(condition)),
            forces.friction,
            forces.disturbance,
            Reference(params.reference),
            _bound_times(cfg),
            batched=True,
        )
        lam.setflags(write=False)  # shared by every caller of the same setup
        return lam

    return _lambda_cache.get(key, compute)


def resolve_gains(params: Params) -> dict[str, Any]:
    """All gains (JSON-ready) with the rule behind each, as `make_controller` takes them."""
    ctl = params.controllers
    bounds, _, _ = uncertainty_bounds(params)
    explicit: dict[str, str] = {}
    if ctl.observer.lipschitz is not None:
        bounds = UncertaintyBounds(gamma=bounds.gamma, lambda_rate=np.asarray(ctl.observer.lipschitz))
        explicit["bounds.lambda_rate"] = "explicit controllers.observer.lipschitz"
    if not np.all(bounds.lambda_rate > 0):
        raise ParamsError(
            f"{params.source}: controllers.bounds.design_condition "
            f"'{ctl.bounds.design_condition}' gives λ̇ = 0 on some joint, so the observer's L would "
            "be 0: design on the uncertain condition or set controllers.observer.lipschitz"
        )
    reference = Reference(params.reference)
    start = reference(0.0)
    # S(0) = α e(0) + (x̂₂(0) − q̇_d(0)) with x̂₂(0) = 0: the robot starts at rest.
    def initial_sliding_of(slope) -> np.ndarray:
        return np.abs(np.asarray(slope) * reference.initial_error - start.v)

    initial_sliding = initial_sliding_of(ctl.sliding_slope)
    own_alpha = {name: getattr(ctl, name).sliding_slope for name in OWN_SLOPE_CONTROLLERS
                 if getattr(ctl, name).sliding_slope is not None}
    try:
        gains = design_gains(
            bounds,
            alpha=ctl.sliding_slope,
            Ts=params.simulation.control_period,
            tsmc_margin=ctl.tsmc.gain_margin,
            esmc_margin=ctl.esmc.gain_margin,
            hostsmc_margin=ctl.hostsmc.gain_margin,
            observer_k=ctl.observer.k,
            residual_mu=ctl.observer.accuracy_factor,
            hostsmc_rule=ctl.hostsmc.rule,
            initial_sliding=initial_sliding if ctl.reaching_time is not None else None,
            reaching_time=ctl.reaching_time,
            own_alpha=own_alpha,
            own_initial_sliding={name: initial_sliding_of(slope) for name, slope in own_alpha.items()},
        )
    except ValueError as exc:
        raise ParamsError(f"{params.source}: controllers: {exc}") from None
    overrides = {
        ("tsmc", "switching_gain"): ctl.tsmc.switching_gain,
        ("esmc", "switching_gain"): ctl.esmc.switching_gain,
        ("hostsmc", "root_gain"): ctl.hostsmc.root_gain,
        ("hostsmc", "integral_gain"): ctl.hostsmc.integral_gain,
    }
    for (controller, name), value in overrides.items():
        if value is not None:
            gains[controller][name] = [float(v) for v in value]
            explicit[f"{controller}.{name}"] = f"explicit controllers.{controller}.{name}"
    gains["rules"].update(explicit)
    baseline_gains(params, bounds, initial_sliding, gains)
    for name, section in controllers_section(params).items():
        if name not in gains and name in _plugin_names():  # a plugin's gains: its config
            gains[name] = section
            gains["rules"][name] = f"controllers.{name} (the plugin's own parameters)"
    return gains


def _plugin_names() -> tuple[str, ...]:
    from stsmc.pipeline.control.registry import plugin_names

    return plugin_names()


def baseline_gains(params: Params, bounds: UncertaintyBounds, initial_sliding: np.ndarray,
                   gains: dict[str, Any]) -> None:
    """The two baselines' gains (method §11) into `gains`, with their rules.

    computed torque: K_p = ω², K_d = 2ζω, ζ = 1, ω = controllers.computed_torque.bandwidth;
    boundary layer: K_ω = m·Γ as TSMC (raised like TSMC's for a reaching-time target), φ =
    w·K_ω·Ts."""
    ctl = params.controllers
    Ts = params.simulation.control_period
    try:
        omega = np.asarray(ctl.computed_torque.bandwidth, dtype=float)
        computed_torque_gains(omega)  # checks ω
        margin = ctl.boundary_layer.gain_margin
        switching = tsmc_switching_gain(bounds.gamma, margin)
        rule = f"K_ω = {margin:g}·Γ (TSMC's rule, eq. 8/11, K_ω ≥ Γ)"
        if ctl.reaching_time is not None:
            switching = np.maximum(switching, bounds.gamma + initial_sliding / ctl.reaching_time)
            rule = (f"K_ω = max({margin:g}·Γ, Γ + |S(0)|/t_r) (TSMC's rule; reach within "
                    f"t_r = {ctl.reaching_time:g} s)")
        width = boundary_layer_width(switching, Ts, ctl.boundary_layer.layer_width)
    except ValueError as exc:
        raise ParamsError(f"{params.source}: controllers: {exc}") from None
    gains["computed_torque"] = {"bandwidth": omega.tolist()}
    gains["boundary_layer"] = {"switching_gain": switching.tolist(), "layer_width": width.tolist()}
    gains["rules"].update({
        "computed_torque.bandwidth": "ω of K_p = ω², K_d = 2ζω, ζ = 1 (method §11: critically "
                                     "damped PD on the nominal model)",
        "boundary_layer.switching_gain": rule,
        "boundary_layer.layer_width": f"φ = {ctl.boundary_layer.layer_width:g}·K_ω·Ts (sampled "
                                      "loop in the layer without overshoot; width in e: φ/α)",
    })

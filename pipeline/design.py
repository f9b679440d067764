"""Resolve every controller gain from the parameter file (SPEC §4).

Bounds come from the model and the design condition's ingredients (λ along the reference,
`stsmc.pipeline.gains.uncertainty_along_reference`), the rules from the paper's equations
(`design_gains`); an explicit value in `params.yaml` replaces a rule's value and says so.
The same gains serve both conditions: the paper designs its controllers once, for the
uncertain robot, and runs them on the certain one too.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stsmc.pipeline.config import Params, ParamsError
from stsmc.pipeline.gains import UncertaintyBounds, design_gains, uncertainty_along_reference
from stsmc.pipeline.reference import Reference


def uncertainty_bounds(params: Params) -> tuple[UncertaintyBounds, np.ndarray, np.ndarray]:
    """(bounds, times, λ samples) of the design condition along the reference."""
    from stsmc.pipeline.simulate import JointForces, compiled_model, plant_variation

    cfg = params.controllers.bounds
    condition = params.conditions.get(cfg.design_condition)
    forces = JointForces(condition)
    times = np.arange(0.0, cfg.horizon + 0.5 * cfg.sample_period, cfg.sample_period)
    if times.size < 3:
        raise ParamsError(
            f"{params.source}: controllers.bounds.sample_period ({cfg.sample_period:g} s) leaves fewer "
            "than 3 samples in controllers.bounds.horizon"
        )
    lam = uncertainty_along_reference(
        compiled_model(),
        compiled_model(plant_variation(condition)),
        forces.friction,
        forces.disturbance,
        Reference(params.reference),
        times,
    )
    bounds = UncertaintyBounds.from_samples(
        lam, times, gamma_margin=cfg.gamma_margin, rate_margin=cfg.rate_margin
    )
    return bounds, times, lam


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
    initial_sliding = np.abs(np.asarray(ctl.sliding_slope) * reference.initial_error - start.v)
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
    return gains

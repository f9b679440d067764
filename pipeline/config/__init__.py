"""Typed parameters of a reproduction, loaded from one YAML file (`params.yaml`).

Every field carries its unit in a comment. Loading is strict: an unknown key, a missing
key, a wrong type or an out-of-range value is a `ParamsError` whose one-line message names
the file, the dotted key and what is allowed. The same file is DVC's `params.yaml`; each
top-level section belongs to one pipeline stage.

The schema is split by what it configures, and this package re-exports the public names
(`from stsmc.pipeline.config import …` is the way in): `base` (ParamsError, the fields'
bounds), `simulation` (simulation, reference, conditions, run), `controllers`, `report`,
`studies` (sweep and its factors, tune, calibrate, infer), `params` (Params), `loading` (YAML →
Params, the overrides) and `validation` (the cross-field checks).
"""

from stsmc.pipeline.config.base import N, ParamsError, vec
from stsmc.pipeline.config.controllers import (
    PLUGIN_SECTIONS,
    BoundaryLayerConfig,
    BoundsConfig,
    ComputedTorqueConfig,
    ControllersConfig,
    EsmcConfig,
    HostsmcConfig,
    ObserverConfig,
    TsmcConfig,
)
from stsmc.pipeline.config.loading import (
    load_params,
    params_from_dict,
    plugin_config,
    with_duration,
    with_values,
)
from stsmc.pipeline.config.params import SIMULATION_SECTIONS, Params
from stsmc.pipeline.config.report import ReportConfig
from stsmc.pipeline.config.simulation import (
    ConditionsConfig,
    DivergenceConfig,
    MeasurementConfig,
    ReferenceConfig,
    RunConfig,
    SimulationConfig,
    UncertaintyConfig,
)
from stsmc.pipeline.config.studies import (
    FACTOR_DISTRIBUTIONS,
    PLUGIN_FACTORS,
    REFERENCE_FAMILIES,
    CalibrateConfig,
    FactorsConfig,
    FactorSpec,
    InferConfig,
    SweepConfig,
    TorqueLimitSet,
    TuneConfig,
    factor,
)
from stsmc.pipeline.config.validation import (
    check_names,
    prior_factors,
    validate,
    validate_calibrate,
    validate_infer,
    validate_sweep,
)

__all__ = [
    "FACTOR_DISTRIBUTIONS",
    "N",
    "PLUGIN_FACTORS",
    "PLUGIN_SECTIONS",
    "REFERENCE_FAMILIES",
    "SIMULATION_SECTIONS",
    "BoundaryLayerConfig",
    "BoundsConfig",
    "CalibrateConfig",
    "ComputedTorqueConfig",
    "ConditionsConfig",
    "ControllersConfig",
    "DivergenceConfig",
    "EsmcConfig",
    "FactorSpec",
    "FactorsConfig",
    "HostsmcConfig",
    "InferConfig",
    "MeasurementConfig",
    "ObserverConfig",
    "Params",
    "ParamsError",
    "ReferenceConfig",
    "ReportConfig",
    "RunConfig",
    "SimulationConfig",
    "SweepConfig",
    "TorqueLimitSet",
    "TsmcConfig",
    "TuneConfig",
    "UncertaintyConfig",
    "check_names",
    "factor",
    "load_params",
    "params_from_dict",
    "plugin_config",
    "prior_factors",
    "validate",
    "validate_calibrate",
    "validate_infer",
    "validate_sweep",
    "vec",
    "with_duration",
    "with_values",
]

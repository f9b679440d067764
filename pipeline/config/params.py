"""`Params`: the whole parameter file, one typed section a field, its canonical dict and hash."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

from stsmc.pipeline.config.base import is_neutral
from stsmc.pipeline.config.controllers import PLUGIN_SECTIONS, ControllersConfig
from stsmc.pipeline.config.report import ReportConfig
from stsmc.pipeline.config.simulation import (
    ConditionsConfig,
    ReferenceConfig,
    RunConfig,
    SimulationConfig,
)
from stsmc.pipeline.config.studies import CalibrateConfig, InferConfig, SweepConfig, TuneConfig

SIMULATION_SECTIONS = ("simulation", "reference", "conditions", "controllers")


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
    infer: InferConfig
    source: str = field(default="", compare=False)  # the file it came from (for messages)

    def to_dict(self) -> dict[str, Any]:
        """The parameters as the YAML file writes them (loads back to an equal Params); an
        optional key at its neutral value is left out (`base.optional`), so the dict, and every
        hash of it, is what it was before that key existed.

        Built once per instance (Params is frozen) and returned as a fresh copy, which the
        caller may change: a tune trial asks its parameters for it four times (≈ 1.5 ms a build,
        ≈ 0.2 ms a copy)."""
        canonical = self.__dict__.get("_canonical_dict")
        if canonical is None:
            canonical = dataclasses.asdict(self)
            canonical.pop("source")
            _drop_neutral(self, canonical)
            factors = self.sweep.factors
            canonical["sweep"]["factors"] = {name: factors.spec(name).to_json()
                                             for name in factors.names()}
            canonical["controllers"].update(canonical["controllers"].pop(PLUGIN_SECTIONS))
            object.__setattr__(self, "_canonical_dict", canonical)  # not a field: eq, hash, replace ignore it
        return _tree_copy(canonical)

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


def _tree_copy(data: Any) -> Any:
    """A copy of a tree of dicts, lists and tuples (what `to_dict` holds; the leaves are
    immutable scalars), ≈ 6× faster than `copy.deepcopy`."""
    if isinstance(data, dict):
        return {key: _tree_copy(value) for key, value in data.items()}
    if isinstance(data, list):
        return [_tree_copy(value) for value in data]
    if isinstance(data, tuple):
        return tuple(_tree_copy(value) for value in data)
    return data


def _drop_neutral(config: Any, data: dict[str, Any]) -> None:
    """Remove from `data` (`dataclasses.asdict(config)`) every optional key at its neutral value,
    in every nested section."""
    for f in dataclasses.fields(config):
        if f.name not in data:
            continue
        value = getattr(config, f.name)
        if is_neutral(f, value):
            del data[f.name]
        elif dataclasses.is_dataclass(value):
            _drop_neutral(value, data[f.name])
        elif isinstance(value, dict):  # the plugins' sections
            for key, item in value.items():
                if dataclasses.is_dataclass(item):
                    _drop_neutral(item, data[f.name][key])

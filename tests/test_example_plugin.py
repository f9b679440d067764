"""examples/stsmc-example-controller: an external controller package, installed with pip and
found through its entry point, runs through `stsmc run` and a tiny `stsmc sweep` like the
built-ins (its params section and design factor included), and enters the claims."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml

from tests.conftest import REPO, edited_params

EXAMPLE = REPO / "examples" / "stsmc-example-controller"
BIN = Path(sys.executable).parent


def _can_build_wheels() -> bool:
    import importlib.util

    try:
        import setuptools
    except ImportError:
        return False
    version = tuple(int(p) for p in setuptools.__version__.split(".")[:2] if p.isdigit())
    return version >= (70, 1) or importlib.util.find_spec("wheel") is not None


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory) -> dict[str, str]:
    """The example pip-installed into a folder of its own (no dependencies, no build isolation:
    offline, seconds) and put on the path: its entry point is then visible to `stsmc` and to
    the sweep's Dask workers, which inherit the environment."""
    folder = tmp_path_factory.mktemp("plugin")
    target = folder / "site"
    # built from a copy: a setuptools build writes build/ and *.egg-info beside its sources
    source = folder / "src"
    shutil.copytree(EXAMPLE, source, ignore=shutil.ignore_patterns("build", "*.egg-info"))
    # without build isolation when this environment can build a wheel itself (setuptools ≥ 70.1
    # has bdist_wheel; older ones need `wheel`), else pip fetches setuptools from its index
    isolation = ["--no-build-isolation"] if _can_build_wheels() else []
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                           *isolation, "--target", str(target), str(source)],
                          capture_output=True, text=True, timeout=180, check=False)
    assert done.returncode == 0, done.stderr
    assert list(target.glob("stsmc_example_controller-*.dist-info/entry_points.txt"))
    path = os.pathsep.join(p for p in (str(target), os.environ.get("PYTHONPATH")) if p)
    return {**os.environ, "PYTHONPATH": path, "COLUMNS": "200"}


def stsmc(env: dict[str, str], *args: str | Path, timeout: float = 240):
    return subprocess.run([str(BIN / "stsmc"), *map(str, args)], capture_output=True, text=True,
                          env=env, cwd="/", timeout=timeout, check=False)


def test_the_plugin_is_registered(plugin_env):
    listed = stsmc(plugin_env, "controllers")
    assert listed.returncode == 0, listed.stderr
    assert "pd_gravity" in listed.stdout and "pd_gravity_stiffness" in listed.stdout
    # and it is not there without the package
    plain = stsmc({**os.environ}, "run", "-p", REPO / "params.yaml", "-c", "pd_gravity",
                  "--duration", "0.1")
    assert plain.returncode == 2 and "unknown controller 'pd_gravity'" in plain.stderr


def test_the_installed_plugin_passes_the_conformance_check(plugin_env):
    # through its entry point, as its author runs it (tests/test_api.py: the broken ones)
    done = stsmc(plugin_env, "controllers", "check", "pd_gravity", "-p", REPO / "params.yaml",
                 "--duration", "0.3")
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert all(line.startswith("ok    ") for line in lines[:-1]) and len(lines) == 8
    assert lines[-2].startswith("ok    engine: a study runs it on drake")
    assert lines[-1] == "pd_gravity: conforms (7 checks)"


def test_the_plugin_runs_through_stsmc_run(plugin_env, tmp_path):
    out = tmp_path / "logs"
    done = stsmc(plugin_env, "run", "-p", REPO / "params.yaml", "-c", "pd_gravity", "-c",
                 "hostsmc", "-k", "uncertain", "--duration", "0.5", "-o", out, "-j", "2", "-q")
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in out.glob("*.mcap")) == ["hostsmc-uncertain.mcap",
                                                         "pd_gravity-uncertain.mcap"]
    from stsmc.pipeline.io.logs import read_run_log

    log = read_run_log(out / "pd_gravity-uncertain.mcap")
    assert log.metadata["status"] == "ok" and len(log.t) == 500
    assert log.metadata["gains"]["pd_gravity"] == {"stiffness": 400.0, "damping": 40.0}  # defaults
    # τ₀ = g₀(q₀) + K_p(q_d − q₀) at the first step (x̂₂ = 0, q̇_d(0) = 0)
    assert abs(log.tau[0]).max() > 0 and bool(pd.isna(log.sliding).all())  # no S: NaN


@pytest.mark.slow
def test_the_plugin_in_a_tiny_sweep_with_its_design_factor(plugin_env, tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(edited_params({
        "controllers.pd_gravity": {"damping": 30.0},  # its section, checked by its config
        "sweep.controllers": ["hostsmc", "pd_gravity"],
        "sweep.factors.pd_gravity_stiffness": {"distribution": "log_uniform", "low": 200.0,
                                               "high": 800.0},
    }), sort_keys=False), encoding="utf-8")
    out = tmp_path / "sweep"
    done = stsmc(plugin_env, "sweep", "-p", params, "--scenarios", "2", "--duration", "0.5",
                 "--out", out, "--workers", "1", "-q")
    assert done.returncode == 0, done.stderr
    table = pd.read_parquet(out / "runs.parquet")
    mine = table[table.controller == "pd_gravity"]
    assert len(mine) == 4 and set(mine.status) == {"ok"}  # 2 scenarios × 2 conditions
    assert mine.pd_gravity_stiffness.between(200.0, 800.0).all()
    assert mine.pd_gravity_stiffness.nunique() == 2  # sampled per scenario
    # the default engine is the compiled twin, which runs only the built-in compiled steps: the
    # plugin's runs went through Drake, and the rows say so
    assert set(mine.engine) == {"drake"}
    assert set(table[table.controller == "hostsmc"].engine) == {"compiled"}
    claims = stsmc(plugin_env, "claims", "-p", params, "--runs", out / "runs.parquet", "--out",
                   out, "--no-figures", "-q")  # the claims' figures: test_claims
    assert claims.returncode == 0, claims.stderr
    document = json.loads((out / "claims.json").read_text())
    assert "versus/pd_gravity/rms_error_m/uncertain" in document["claims"]
    assert document["claims"]["versus/pd_gravity/errors"]["n"] == 2
    # a bad value in its section is one line, exit 2, like any other key
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(edited_params({"controllers.pd_gravity": {"stiffness": 0.0}}),
                                  sort_keys=False), encoding="utf-8")
    refused = stsmc(plugin_env, "run", "-p", bad, "-c", "pd_gravity", "--duration", "0.1")
    assert refused.returncode == 2
    assert refused.stderr.strip() == (f"error: {bad}: controllers.pd_gravity.stiffness must be "
                                      "> 0, got 0.0")

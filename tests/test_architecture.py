"""The tree's rules: every module imports alone (no import cycle hides behind an import order),
and no package module imports another module's private name. Exact checks: no tolerance."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE_FOLDERS = {"cli": "stsmc.cli", "api": "stsmc.api", "pipeline": "stsmc.pipeline",
                   "models": "stsmc.models"}

# Each module imported first, in one interpreter: the stsmc modules of the last import are
# dropped before the next (third-party ones stay loaded, which changes no import order of ours).
IMPORT_EACH_ALONE = """
import importlib, json, sys, traceback
failures = {}
for name in json.loads(sys.argv[1]):
    for loaded in [m for m in sys.modules if m == "stsmc" or m.startswith("stsmc.")]:
        del sys.modules[loaded]
    try:
        importlib.import_module(name)
    except Exception as exc:
        failures[name] = f"{type(exc).__name__}: {exc}"
print(json.dumps(failures))
"""


def module_names() -> list[str]:
    names = []
    for folder, package in PACKAGE_FOLDERS.items():
        for path in sorted((REPO / folder).rglob("*.py")):
            parts = path.relative_to(REPO / folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            names.append(".".join((package, *parts)))
    return names


def test_every_module_imports_alone():
    out = subprocess.run([sys.executable, "-c", IMPORT_EACH_ALONE, json.dumps(module_names())],
                         capture_output=True, text=True, check=True, cwd=REPO).stdout
    failures = json.loads(out.strip().splitlines()[-1])
    assert not failures, "\n".join(f"{name}: {why}" for name, why in failures.items())


def private_imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return [f"{path.relative_to(REPO)}:{node.lineno}: {alias.name} from {node.module}"
            for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
            and (node.module or "").startswith("stsmc")
            for alias in node.names if alias.name.startswith("_")]


def test_no_package_module_imports_a_private_name():
    found = [line for folder in PACKAGE_FOLDERS for path in sorted((REPO / folder).rglob("*.py"))
             for line in private_imports(path)]
    assert not found, "\n".join(found)


def test_the_private_import_check_fails_on_one(tmp_path):
    module = tmp_path / "module.py"
    module.write_text("from stsmc.pipeline.config.base import _hidden\n", encoding="utf-8")
    global REPO
    saved, REPO = REPO, tmp_path
    try:
        assert private_imports(module) == [
            "module.py:1: _hidden from stsmc.pipeline.config.base"]
    finally:
        REPO = saved


# What needs no robot does not load Drake: a parameter file read and checked (every command
# does it first: its joint limits come from the URDF's text) and the claims of a sweep.
WITHOUT_DRAKE = """
import json, sys
from stsmc.pipeline.config import load_params
from stsmc.pipeline.studies.sweep.factors import analyse_sweep  # noqa: F401
load_params(sys.argv[1])
print(json.dumps(sorted(m for m in sys.modules if m == "pydrake" or m.startswith("pydrake."))))
"""


def test_a_parameter_file_is_read_and_checked_without_drake():
    done = subprocess.run([sys.executable, "-c", WITHOUT_DRAKE, str(REPO / "params.yaml")],
                          capture_output=True, text=True, cwd=REPO, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == []


# What reads or analyses a study's files does not load Dask: the single runs' report and its
# study sections, a sweep's claims, the analyses of `--analyse-only` (the local cluster is
# `studies.local_cluster`, imported when a study starts one).
WITHOUT_DASK = """
import json, sys
import stsmc.cli.main, stsmc.pipeline.report.install, stsmc.pipeline.studies.sweep.factors
import stsmc.pipeline.studies.tune.analysis, stsmc.pipeline.studies.calibrate.analysis
import stsmc.pipeline.studies.infer.analysis, stsmc.pipeline.studies.engine
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in ("dask", "distributed"))))
"""


def test_the_report_and_the_analyses_load_without_dask():
    done = subprocess.run([sys.executable, "-c", WITHOUT_DASK], capture_output=True, text=True,
                          cwd=REPO, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == []

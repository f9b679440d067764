# Two commands on a fresh machine (Python ≥ 3.11 with pip and venv):
#   make reproduce   — install into .venv and run the full reproduction (stsmc reproduce)
#   make test        — install into .venv (with dev tools) and run the test suite
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
# CI's sweep regression: the claims of 3 scenarios × 1.5 s (past T₀ = 1 s, so the t ≥ T₀
# claims are decided too)
SWEEP_BASELINE := results/baselines/sweep-tiny/claims.json

.PHONY: reproduce test test-fast bytecode check bench docs lint clean constraints results reproduce-results verify-results analyses sweep tune calibrate infer screenshot

# constraints.txt pins every dependency to the versions the committed results were made
# with, so a fresh machine reproduces them bit for bit (regenerate it with `make constraints`).
$(BIN)/.stsmc-installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev]'
	touch $@

constraints: $(BIN)/.stsmc-installed
	$(BIN)/python -m pip freeze --exclude-editable | grep -v '^stsmc' > constraints.txt

reproduce: $(BIN)/.stsmc-installed
	$(BIN)/stsmc reproduce

# The scenario space of params.yaml's `sweep` section on a local Dask cluster (results/sweep/).
sweep: $(BIN)/.stsmc-installed
	$(BIN)/stsmc sweep

# Each controller tuned with the same budget on params.yaml's tune setups (results/tune/).
tune: $(BIN)/.stsmc-installed
	$(BIN)/stsmc tune

# The setup nearest the paper's Tables 1–2, searched from the committed sweep (results/calibration/).
calibrate: $(BIN)/.stsmc-installed
	$(BIN)/stsmc calibrate

# Which setups give the paper's Tables 1–2 (method §13, results/inference/): ABC-SMC on a local Dask
# cluster, going on from the committed history (--resume; --across-code because the code has
# changed since it was made: sound while `make verify-results` shows its stored particles
# bit-identical under the current code), then recorded in dvc.lock and read by its analysis and
# the report. Raise infer.max_generations or infer.budget_runs to go further. Not in `make
# results`: its DVC stage is frozen, so `dvc repro` uses the committed inference as it is.
infer: $(BIN)/.stsmc-installed
	$(BIN)/stsmc infer --resume --across-code
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc repro --single-item fingerprint
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc commit --force infer
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc repro infer_report report

# The suite on pytest-xdist (in the dev tools): one worker per core, at most 4 (the study tests
# start Dask workers of their own), each test module whole on one worker (its module fixtures
# are computed once), the longest modules first (tests/conftest.py's LONGEST_MODULES_FIRST).
# Serially: `$(BIN)/python -m pytest -q`.
# The suite in tiers (the `slow` marker, pyproject.toml): `make test` runs every test — the
# README's and CI's command; `make test-fast` leaves out the slow tier (Dask clusters, DVC clones,
# full-length runs), for the loop after a small change.
# Both first write the bytecode of the package's own modules (`bytecode`).
PYTEST_PARALLEL := -n auto --maxprocesses 4 --dist loadscope --no-loadscope-reorder
test: bytecode
	$(BIN)/ruff check api cli pipeline models tests benchmarks examples
	$(BIN)/python -m pytest -q $(PYTEST_PARALLEL)

test-fast: bytecode
	$(BIN)/ruff check api cli pipeline models tests benchmarks examples
	$(BIN)/python -m pytest -q $(PYTEST_PARALLEL) -m "not slow"

# The editable install leaves the package's own modules (api/, cli/, pipeline/, models/)
# uncompiled (pip compiles only what it copies); where PYTHONDONTWRITEBYTECODE is set, no
# process writes their bytecode either, so every `stsmc` command and Dask worker the suite
# starts would compile them from source again. compileall writes only what is missing or
# stale; git ignores __pycache__/.
bytecode: $(BIN)/.stsmc-installed
	$(BIN)/python -m compileall -q api cli pipeline models > /dev/null

# After any change to the source: rebuild the committed results (dvc repro: logs, metrics,
# tables, figures, report, dvc.lock) and the short CI baseline, then commit them.
results: $(BIN)/.stsmc-installed
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc repro
	$(BIN)/stsmc check --duration 2 --baseline results/baselines/short-2s/metrics.json --write-baseline
	$(BIN)/stsmc check --sweep-baseline $(SWEEP_BASELINE) --scenarios 3 --duration 1.5 --write-baseline

# Every committed result rebuilt from params.yaml and the code alone — the single runs, the
# sweep, the tune, the calibration and every analysis (dvc repro --force; the frozen inference
# as committed: `make infer`) and the CI baselines — then compared with HEAD's value by value
# (stsmc verify --against-head: a study's table by its values, only the revision stamps may
# differ). ≈ 48 min on 2 cores here. It rewrites results/ and dvc.lock: `git checkout results
# dvc.lock` afterwards, or commit the new stamps.
reproduce-results: $(BIN)/.stsmc-installed
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc repro --force
	$(BIN)/stsmc check --duration 2 --baseline results/baselines/short-2s/metrics.json --write-baseline
	$(BIN)/stsmc check --sweep-baseline $(SWEEP_BASELINE) --scenarios 3 --duration 1.5 --write-baseline
	$(BIN)/stsmc verify --against-head

# dvc.yaml's stages depend on the code's fingerprints (fingerprints/, docs/design/dvc-fingerprint.md):
# a target that records studies with `dvc commit` first writes them for the current code.
# After a change to the source that should move no number (a refactor), instead of `make
# results`: a seeded sample of every committed study evaluated again and compared with its rows
# (stsmc verify: sweep scenarios, tune trials, calibration setups, the inference's particles,
# and the tune's, the calibration's and the inference's analyses), then dvc.lock records the new
# code for the studies (dvc commit; the inference's stage too: frozen, DVC would never rerun it,
# but its entry would go on naming the code before the change, which the sample has just shown
# to give the same numbers), the cheap stages run again (the single runs, the sweep's claims,
# the studies' analyses, the report, the replays), and every committed file must be as it was
# but for the revision stamps. ≈ 3–4 min on 2 cores before the inference, which adds its
# particles' runs on the twin and its best setup's six runs on Drake (here and in infer_report).
verify-results: $(BIN)/.stsmc-installed
	$(BIN)/stsmc verify
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc repro --single-item fingerprint
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc commit --force sweep tune calibrate infer
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc repro
	$(BIN)/stsmc verify --against-head

# After a change to the claims, the reports or their figures only (the studies' runs do not
# move: their units are verified), instead of `make results`: the studies recorded as they are,
# then every stage after them (the sweep's claims, the tune's claims, the calibration's and the
# inference's reports, the single runs, the report) run again from the committed tables; commit
# what changed.
analyses: $(BIN)/.stsmc-installed
	$(BIN)/stsmc verify --units-only
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc repro --single-item fingerprint
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc commit --force sweep tune calibrate infer
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc repro

check: $(BIN)/.stsmc-installed
	$(BIN)/stsmc check --duration 2 --baseline results/baselines/short-2s/metrics.json
	$(BIN)/stsmc check --sweep-baseline $(SWEEP_BASELINE)

# The benchmarks on an idle machine; each writes its figures and the machine to
# benchmarks/results/*.json, and docs/performance.md is generated from those files.
bench: $(BIN)/.stsmc-installed
	$(BIN)/python benchmarks/bench_engine.py --json benchmarks/results/bench_engine.json
	$(BIN)/python benchmarks/bench_run.py --json benchmarks/results/bench_run.json
	$(BIN)/python benchmarks/bench_sweep.py --scenarios 16 --workers 2 --engines compiled --json benchmarks/results/bench_sweep.json
	$(BIN)/python benchmarks/bench_logs.py
	$(BIN)/python benchmarks/bench_inference.py --json benchmarks/results/bench_inference.json
	$(BIN)/python benchmarks/bench_analyses.py --json benchmarks/results/bench_analyses.json
	$(BIN)/python benchmarks/performance.py

# docs/cli.md from the Typer app (tests/test_docs.py fails when it is stale)
docs: $(BIN)/.stsmc-installed
	cd /tmp && $(CURDIR)/$(BIN)/typer stsmc.cli.main utils docs --name stsmc --title "Command line reference" --output $(CURDIR)/docs/cli.md
	$(BIN)/python benchmarks/performance.py

# docs/replay.png from the logs (make reproduce first) with headless Chromium (Debian: chromium)
screenshot: $(BIN)/.stsmc-installed
	STSMC=$(BIN)/stsmc bash scripts/screenshot_replay.sh docs/replay.png

lint: $(BIN)/.stsmc-installed
	$(BIN)/ruff check api cli pipeline models tests benchmarks examples

clean:
	rm -rf $(VENV) build *.egg-info

"""Speed of the reproduction: real-time factor per run and where the time goes.

    python benchmarks/bench_run.py [--params params.yaml] [--repeat 3] [--skip-cli]

For each controller × condition of the default parameters (10 s at 1 kHz), it measures
  - the headline: simulate + write the MCAP log, un-instrumented, best of --repeat;
  - a breakdown from one instrumented run: nominal-model terms (Drake calls from Python),
    observer update, the rest of the controller, Drake (integrator + event dispatch + the
    adapter's bookkeeping), the true λ after the run, and the log write;
and then the wall time of the default `stsmc run` (all six runs, both cores), as a user runs it.
Timings, not assertions: this is a measurement script, not a test.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


class Timer:
    def __init__(self) -> None:
        self.total = 0.0

    def wrap(self, function):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self.total += time.perf_counter() - start

        return timed


def instrumented_run(params, controller_name, condition_name, gains, *, true_uncertainty=True):
    """One run with timers around the model, the observer, the controller and λ."""
    import stsmc.pipeline.controllers as controllers
    import stsmc.pipeline.simulate as simulate

    timers = {name: Timer() for name in ("model", "observer", "controller", "lambda")}
    original_make = controllers.make_controller
    original_lambda = simulate.TrueUncertainty.__call__

    def make(name, model, gains_, **kwargs):
        model.terms = timers["model"].wrap(model.terms)
        controller = original_make(name, model, gains_, **kwargs)
        if hasattr(controller, "observer"):
            controller.observer.advance = timers["observer"].wrap(controller.observer.advance)
        controller.step = timers["controller"].wrap(controller.step)
        return controller

    controllers.make_controller = make
    simulate.TrueUncertainty.__call__ = lambda self, *a: timers["lambda"].wrap(original_lambda)(self, *a)
    try:
        outcome = simulate.simulate_run(
            params=params, controller_name=controller_name, condition_name=condition_name,
            gains=gains, metadata={}, true_uncertainty=true_uncertainty,
        )
    finally:
        controllers.make_controller = original_make
        simulate.TrueUncertainty.__call__ = original_lambda
    return outcome, {name: t.total for name, t in timers.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default=str(REPO / "params.yaml"))
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--skip-cli", action="store_true", help="do not time the full `stsmc run`")
    args = parser.parse_args()

    from stsmc.pipeline.config import load_params
    from stsmc.pipeline.design import resolve_gains
    from stsmc.pipeline.interfaces import CONDITION_NAMES, CONTROLLER_NAMES
    from stsmc.pipeline.logs import write_run_log
    from stsmc.pipeline.provenance import provenance
    from stsmc.pipeline.simulate import simulate_run

    params = load_params(args.params)
    start = time.perf_counter()
    gains = resolve_gains(params)
    print(f"gain design (bounds along the reference): {time.perf_counter() - start:.3f} s")
    metadata = {"params": params.simulation_dict(), "gains": gains, **provenance(params.hash())}
    duration = params.simulation.duration
    print(f"{duration:g} s per run at Ts = {params.simulation.control_period * 1e3:g} ms, "
          f"integrator {params.simulation.integrator}\n")
    header = (f"{'run':<19}{'sim+log':>9}{'×RT':>7} |{'model':>7}{'observer':>9}{'ctrl rest':>10}"
              f"{'Drake+adapter':>14}{'λ':>7}{'log':>7}  [s]")
    print(header)
    print("-" * len(header))
    with tempfile.TemporaryDirectory() as tmp:
        for controller in CONTROLLER_NAMES:
            for condition in CONDITION_NAMES:
                best = float("inf")
                for _ in range(args.repeat):
                    begin = time.perf_counter()
                    outcome = simulate_run(params=params, controller_name=controller,
                                           condition_name=condition, gains=gains, metadata=metadata)
                    write_run_log(Path(tmp) / "run.mcap", outcome.log)
                    best = min(best, time.perf_counter() - begin)
                outcome, parts = instrumented_run(params, controller, condition, gains)
                begin = time.perf_counter()
                write_run_log(Path(tmp) / "run.mcap",
                              type(outcome.log)(**{**outcome.log.__dict__, "metadata": {**outcome.log.metadata, **metadata}}))
                log_time = time.perf_counter() - begin
                controller_rest = parts["controller"] - parts["model"] - parts["observer"]
                drake = outcome.wall_time - parts["controller"] - parts["lambda"]
                print(f"{controller + '-' + condition:<19}{best:>9.3f}{duration / best:>7.1f} |"
                      f"{parts['model']:>7.3f}{parts['observer']:>9.3f}{controller_rest:>10.3f}"
                      f"{drake:>14.3f}{parts['lambda']:>7.3f}{log_time:>7.3f}")
    print("\n(breakdown columns come from one instrumented run; timers add ~0.5 µs per call)")
    if not args.skip_cli:
        with tempfile.TemporaryDirectory() as tmp:
            begin = time.perf_counter()
            subprocess.run([str(Path(sys.executable).with_name("stsmc")), "run", "--params", args.params,
                            "--out", tmp, "--quiet"], check=True, cwd=REPO)
            print(f"\ndefault `stsmc run` (6 runs, 2 workers, incl. start-up): "
                  f"{time.perf_counter() - begin:.2f} s wall")


if __name__ == "__main__":
    main()

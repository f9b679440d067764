"""Are pyabc's samplers deterministic? The same toy ABC-SMC twice per sampler, same seed.

    python benchmarks/pyabc_sampler_determinism.py [--samplers single multicore dask engine]

The toy: two parameters uniform on [0, 1], a deterministic model y = a + b², distance |y − 0.5|,
population 50, 3 generations (ε: the weighted median, generation 0 at ε = 1), numpy's global
RandomState seeded with 2018 before each run. A run prints the sha256 of its last population
(parameters and weights) and its evaluation count. Measured here (pyabc 0.13.0, 2 cores):
  SingleCoreSampler                    the same posterior twice (259 evaluations each);
  MulticoreEvalParallelSampler(2)      another posterior each run (253, 239 evaluations);
  DaskDistributedSampler (2 workers)   another posterior each run (237, 277 evaluations);
  stsmc's EngineSampler, 1 and 2 local Dask workers: the same posterior.
The parallel samplers reseed numpy in every worker from the operating system
(`np.random.seed()`) and accept the first n particles to finish, so neither the seed nor the
worker count fixes their output; `stsmc.pipeline.studies.infer.abc_smc` explains the sampler that
stsmc infer uses instead. Timings, not assertions: a measurement script.
"""

from __future__ import annotations

import argparse
import hashlib
import logging
import tempfile
import time
from pathlib import Path

import numpy as np

logging.getLogger("ABC").setLevel(logging.WARNING)


def model(p):
    return {"y": p["a"] + p["b"] ** 2}


def distance(x, x0):
    return abs(x["y"] - x0["y"])


def digest(frame, weights) -> str:
    return hashlib.sha256(frame.to_numpy().tobytes() + weights.tobytes()).hexdigest()[:12]


def run_pyabc(sampler, label: str) -> None:
    import pyabc

    np.random.seed(2018)
    prior = pyabc.Distribution(a=pyabc.RV("uniform", 0, 1), b=pyabc.RV("uniform", 0, 1))
    abc = pyabc.ABCSMC(model, prior, distance, population_size=50, sampler=sampler,
                       eps=pyabc.QuantileEpsilon(initial_epsilon=1.0, alpha=0.5))
    abc.new("sqlite:///" + str(Path(tempfile.mkdtemp()) / "toy.db"), {"y": 0.5})
    start = time.perf_counter()
    history = abc.run(max_nr_populations=3)
    frame, weights = history.get_distribution(0, history.max_t)
    print(f"{label}: posterior {digest(frame, weights)}, {history.total_nr_simulations} "
          f"evaluations, {time.perf_counter() - start:.1f} s", flush=True)


def _toy_task(a: float, b: float) -> float:
    return abs(a + b**2 - 0.5)


def run_engine(workers: int) -> None:
    """The same toy on stsmc's sampler, evaluated on a local Dask cluster of `workers`."""
    import pyabc
    from distributed import Client, LocalCluster

    from stsmc.pipeline.studies.infer.abc_smc import AbcSettings, run_abc
    from stsmc.pipeline.studies.infer.history import database_url

    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, host="127.0.0.1",
                           scheduler_port=0, dashboard_address="127.0.0.1:0")
    client = Client(cluster)

    def evaluate(batch):
        futures = {key: client.submit(_toy_task, theta["a"], theta["b"], pure=False)
                   for key, theta in batch}
        return {key: future.result() for key, future in futures.items()}

    path = Path(tempfile.mkdtemp()) / "toy.db"
    settings = AbcSettings(seed=2018, population=50, max_generations=3, max_evaluations=10**6,
                           minimum_epsilon=0.0, epsilon_drop=0.0, epsilon_quantile=0.5)
    start = time.perf_counter()
    run_abc(["a", "b"], settings, evaluate, path, {"toy": 1})
    history = pyabc.History(database_url(path), create=False)
    frame, weights = history.get_distribution(0, history.max_t)
    print(f"EngineSampler ({workers} workers): posterior {digest(frame, weights)}, "
          f"{history.total_nr_simulations} evaluations, {time.perf_counter() - start:.1f} s",
          flush=True)
    client.close()
    cluster.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samplers", nargs="+", default=["single", "multicore", "dask", "engine"],
                        choices=["single", "multicore", "dask", "engine"])
    args = parser.parse_args()
    import pyabc

    for name in args.samplers:
        if name == "single":
            for i in range(2):
                run_pyabc(pyabc.SingleCoreSampler(), f"SingleCoreSampler, run {i + 1}")
        elif name == "multicore":
            for i in range(2):
                run_pyabc(pyabc.MulticoreEvalParallelSampler(n_procs=2),
                          f"MulticoreEvalParallelSampler(2), run {i + 1}")
        elif name == "dask":
            from distributed import Client, LocalCluster

            cluster = LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                                   scheduler_port=0, dashboard_address="127.0.0.1:0")
            client = Client(cluster)
            for i in range(2):
                run_pyabc(pyabc.sampler.DaskDistributedSampler(client),
                          f"DaskDistributedSampler (2 workers), run {i + 1}")
            client.close()
            cluster.close()
        else:
            for workers in (1, 2):
                run_engine(workers)


if __name__ == "__main__":
    main()

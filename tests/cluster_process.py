"""A local Dask cluster in a process of its own, for the tests' `shared_cluster` fixture
(tests/conftest.py): the studies' own `local_cluster` of 2 worker processes with their worker
plugin. Prints the scheduler's address on one line, then serves until its stdin closes (the
fixture's teardown, or the test process's exit, whichever comes first), and closes the
cluster. Its own process: the test process itself forks (`stsmc run`'s worker pool) and
handles signals, which a cluster's event-loop thread in it would share.

    python -m tests.cluster_process   # from the repository's root
"""

from __future__ import annotations

import sys


def main() -> None:
    from distributed import Client

    from stsmc.pipeline.studies.local_cluster import LocalWorkerSetup, local_cluster

    cluster = local_cluster(2)
    try:
        with Client(cluster, set_as_default=False) as client:
            client.register_plugin(LocalWorkerSetup())
        print(cluster.scheduler_address, flush=True)
        sys.stdin.read()  # until EOF
    finally:
        cluster.close()


if __name__ == "__main__":
    main()

"""A local Dask cluster in a process of its own, for the tests' `shared_cluster` fixture
(tests/conftest.py): the one a study starts itself (`engine.connect`: `local_cluster` and its
worker plugin), of 2 worker processes. Prints the scheduler's address on one line, then serves
until its stdin closes (the fixture's teardown, or the test process's exit, whichever comes
first), and closes the cluster. Its own process: the test process itself forks (`stsmc run`'s
worker pool) and handles signals, which a cluster's event-loop thread in it would share.

    python -m tests.cluster_process   # from the repository's root
"""

from __future__ import annotations

import sys


def main() -> None:
    from stsmc.pipeline.studies.engine import connect, disconnect

    client, cluster = connect(None, 2, 10.0)
    try:
        print(cluster.scheduler_address, flush=True)
        sys.stdin.read()  # until EOF
    finally:
        disconnect(client, cluster)


if __name__ == "__main__":
    main()

"""What the tests that start stsmc as a process share: waiting for a condition, and stopping
the process once it holds (a signal to its group, as Ctrl-C in a terminal, or to it alone),
always leaving no process behind; a study interrupted, then resumed (`from
tests.process_control import …`)."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Callable


def wait_until(condition: Callable[[], bool], timeout: float, what: str) -> None:
    """Poll `condition` until it holds; AssertionError naming `what` after `timeout` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.02)


def start(args: list[str], **kwargs) -> subprocess.Popen:
    """`args` in a session of its own (so a signal to its group reaches only it and its
    children), its output captured as text."""
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, **kwargs)


def act_when(process: subprocess.Popen, ready: Callable[[], bool], what: str,
             act: Callable[[], None], *, timeout: float = 180,
             exit_timeout: float = 60) -> tuple[str, str]:
    """Once `ready()` holds, `act()` (a signal, or a fault: a worker or a scheduler killed);
    wait for the process (started by `start`) to exit and return its (stdout, stderr).
    Whatever happens, its group is killed if it is still there."""
    try:
        wait_until(ready, timeout, what)
        act()
        return process.communicate(timeout=exit_timeout)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=10)


def signal_when(process: subprocess.Popen, ready: Callable[[], bool], what: str, *,
                signum: int = signal.SIGINT, to_group: bool = True, timeout: float = 180,
                exit_timeout: float = 60) -> str:
    """Once `ready()` holds, send `signum` to the process's group (as Ctrl-C: every process of
    it) or, with `to_group=False`, to the process alone; wait for it to exit and return its
    stderr (`act_when`)."""

    def send() -> None:
        if to_group:
            os.killpg(process.pid, signum)
        else:
            process.send_signal(signum)

    return act_when(process, ready, what, send, timeout=timeout, exit_timeout=exit_timeout)[1]


def interrupt_then_resume(args: list[str], resume: Callable[[], subprocess.CompletedProcess],
                          finished: Callable[[], int], at_least: int, what: str, *,
                          signum: int = signal.SIGINT, to_group: bool = True,
                          timeout: float = 180,
                          stopped: Callable[[str], None] | None = None,
                          ) -> tuple[str, int, subprocess.CompletedProcess]:
    """A study (`args`, started from /) sent `signum` (`signal_when`) once `finished()` — the
    count of its part files — reaches `at_least` (`what` names them for a timeout), must stop
    with exit code 128 + signum and no traceback; `stopped(stderr)` checks what it left, then
    `resume()` (the same study with --resume) must succeed, saying it kept those parts.
    Returns (the interrupted study's stderr, the parts it kept, the resumed process)."""
    process = start(args, cwd="/")
    stderr = signal_when(process, lambda: finished() >= at_least, what, signum=signum,
                         to_group=to_group, timeout=timeout)
    assert process.returncode == 128 + signum, stderr
    assert "Traceback" not in stderr, stderr
    if stopped is not None:
        stopped(stderr)
    kept = finished()
    resumed = resume()
    assert resumed.returncode == 0, resumed.stderr
    assert f"{kept} kept" in resumed.stdout, resumed.stdout
    return stderr, kept, resumed

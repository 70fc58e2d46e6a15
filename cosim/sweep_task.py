"""The Dask task of a design study: one batch of closed loops, run in a `cosim-native batch`
process (JSON lines in and out, see native/src/batch.rs). Only the standard library, so that a
worker needs nothing of this package: `cosim.sweep` ships this module to the workers by value.

Each worker thread keeps its `cosim-native batch` process from one task to the next, so the FMUs
are unpacked once per worker, not once per task. The process answers line by line; the task sends
the batch from one thread and reads the answers in another (no pipe can fill up). When the worker goes
away, the process reads the end of its input and exits.
"""

from __future__ import annotations

import collections
import os
import socket
import subprocess
import sys
import threading
import time

#: Where the processes are kept: on `sys`, which every deserialization of this module's code
#: shares within a worker process (the module itself arrives anew with each task).
_REGISTRY = "_cosim_sweep_batch_processes"


def _process(native: str, fmus: tuple[tuple[str, str], ...]) -> subprocess.Popen:
    registry = sys.__dict__.setdefault(_REGISTRY, {})
    key = (threading.get_ident(), native, fmus)
    proc = registry.get(key)
    if proc is None or proc.poll() is not None:
        proc = subprocess.Popen([native, "batch", *(a for role, path in fmus for a in (f"--{role}", path))],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, bufsize=1)
        # Whatever the process says on stderr is read as it comes (a full pipe would stall it);
        # the last lines are kept for the message of a process that stops.
        proc.last_lines = collections.deque(maxlen=5)
        threading.Thread(target=_drain, args=(proc,), daemon=True).start()
        registry[key] = proc
    return proc


def _drain(proc: subprocess.Popen) -> None:
    for line in proc.stderr:
        proc.last_lines.append(line.rstrip("\n"))


def forget(native: str, fmus: tuple[tuple[str, str], ...]) -> str:
    """Ends and drops this thread's process; returns the last line it wrote on stderr."""
    registry = sys.__dict__.setdefault(_REGISTRY, {})
    proc = registry.pop((threading.get_ident(), native, fmus), None)
    if proc is None:
        return "(no process)"
    proc.kill()
    proc.wait()
    time.sleep(0.05)  # the drain thread reads what was left in the pipe
    lines = [line for line in proc.last_lines if line.strip()]
    return lines[-1] if lines else f"exit status {proc.returncode}"


def run_batch(lines: list[str], native: str, fmus: tuple[tuple[str, str], ...]) -> dict:
    """The task: runs the batch on this worker (which may name another binary in COSIM_NATIVE);
    see :func:`run_lines`."""
    native = os.environ.get("COSIM_NATIVE", native)
    for what, path in (("cosim-native", native),) + tuple((f"{role} FMU", path) for role, path in fmus):
        if not os.path.exists(path):
            raise FileNotFoundError(f"{what} not found on worker {socket.gethostname()}: {path}")
    return run_lines(lines, native, fmus)


def run_lines(lines: list[str], native: str, fmus: tuple[tuple[str, str], ...]) -> dict:
    """Runs the batch through this thread's `cosim-native batch` process, which loads the FMUs of
    `fmus` ((role, path) pairs: plant, controller and, for a case with an actuator section,
    actuator); returns its result lines as text (one per input line, in order), where it ran and
    how long it took."""
    start = time.perf_counter()
    proc = _process(native, fmus)
    rows = []

    def send():
        try:
            proc.stdin.write("".join(line + "\n" for line in lines))
            proc.stdin.flush()
        except OSError:
            pass  # the process died: the reader below finds its output cut short

    # One thread writes while this one reads, so neither pipe can fill up and stall the other.
    writer = threading.Thread(target=send, daemon=True)
    writer.start()
    try:
        for _ in lines:
            answer = proc.stdout.readline()
            if not answer:
                raise EOFError
            rows.append(answer.rstrip("\n"))  # parsed by the client, once
    except (OSError, EOFError):
        why = forget(native, fmus)
        raise RuntimeError(f"cosim-native batch stopped after {len(rows)} of {len(lines)} runs: {why}") from None
    finally:
        writer.join(timeout=60)
    return {"rows": rows, "host": socket.gethostname(), "pid": os.getpid(), "seconds": time.perf_counter() - start}

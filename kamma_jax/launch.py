"""Start N local CPU processes of one command under jax.distributed, without a cluster launcher.

    python -m kamma_jax.launch --processes 2 -- train.py --config configs/smoke.yaml
    python -m kamma_jax.launch --processes 2 -- -m kamma_jax.grid tiny --out /tmp/tiny

Each process gets a localhost coordinator on a free port through JAX_COORDINATOR_ADDRESS,
JAX_NUM_PROCESSES and JAX_PROCESS_ID (read by kamma_jax.distributed) and JAX_PLATFORMS=cpu
unless set. Process 0 prints as the command alone would (its output is passed through
untouched); the others' lines, normally none but errors, come prefixed `[process I]`. SIGINT
and SIGTERM are forwarded once to every process (they run in their own sessions, so a terminal's
Ctrl-C reaches them only through here). The exit status is the first non-zero status a process
ends with (130 for a stop), else 0; once one process failed, the rest get GRACE_S seconds to
end, then are killed (they would wait for the failed one in their next collective).
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import IO

from kamma_jax.distributed import ENV
from kamma_jax.errors import ArgumentParser, UserError, finish, run_command

GRACE_S = 60.0
"""How long the other processes may take to end once one failed (a last checkpoint included)."""


def free_port() -> int:
    """A TCP port on localhost that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def _prefix(stream: IO[str], label: str) -> None:
    """Copy a process's output line by line to stderr, each line labelled."""
    for line in stream:
        sys.stderr.write(f"{label} {line}")
        sys.stderr.flush()


def _status(code: int) -> int:
    """A process's exit status as a shell reports it (128 + N for a signal N)."""
    return 128 - code if code < 0 else code


def start(command: list[str], processes: int) -> tuple[list[subprocess.Popen], list[threading.Thread]]:
    """The N processes of `command` (arguments to the Python interpreter), process 0 first, and
    the threads copying the others' output."""
    address = f"localhost:{free_port()}"
    procs, copiers = [], []
    for i in range(processes):
        env = {**os.environ, ENV["coordinator"]: address, ENV["num_processes"]: str(processes),
               ENV["process_id"]: str(i)}
        env.setdefault("JAX_PLATFORMS", "cpu")
        piped = {} if i == 0 else {"stdout": subprocess.PIPE, "stderr": subprocess.STDOUT,
                                   "text": True}
        proc = subprocess.Popen([sys.executable, *command], env=env, start_new_session=True,
                                **piped)
        if i:
            copiers.append(threading.Thread(target=_prefix, args=(proc.stdout, f"[process {i}]"),
                                            daemon=True))
            copiers[-1].start()
        procs.append(proc)
    return procs, copiers


def wait(procs: list[subprocess.Popen]) -> int:
    """Wait for every process; the first non-zero exit status, else 0."""
    first, failed_at = 0, None
    running = list(procs)
    while running:
        for p in list(running):
            if p.poll() is not None:
                running.remove(p)
                if p.returncode and not first:
                    first, failed_at = _status(p.returncode), time.monotonic()
        if failed_at is not None and running and time.monotonic() - failed_at > GRACE_S:
            for p in running:
                p.kill()
        time.sleep(0.1)
    return first


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m kamma_jax.launch", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--processes", type=int, required=True, metavar="N",
                    help="how many local processes train together")
    ap.add_argument("command", nargs=argparse.REMAINDER,
                    help="after --: what to run with the Python interpreter (a script and its "
                         "arguments, or -m MODULE ...)")
    args = ap.parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if args.processes < 1:
        raise UserError(f"--processes must be positive, got {args.processes}")
    if not command:
        raise UserError("no command: put it after --, e.g. -- train.py --config configs/smoke.yaml")
    procs, copiers = start(command, args.processes)

    def forward(signum: int, _frame: object) -> None:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signum)

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, forward)
    code = wait(procs)
    for t in copiers:
        t.join(timeout=5)
    return code


if __name__ == "__main__":
    finish(run_command(main))

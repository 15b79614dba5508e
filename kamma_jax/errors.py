"""User errors and how every command line reports them: one line, exit status 2.

A `UserError` is a problem the user can fix (a bad value, a run directory in the wrong state, an
unreadable checkpoint, a full disk); its message names the bad value and what to do. Anything
else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import threading
import traceback
from collections.abc import Callable, Iterator
from typing import Any, NoReturn, TextIO

EXIT_DIVERGED = 1
EXIT_FAILED = 1
"""A bug's traceback in one of several processes (one process keeps Python's own exit)."""
EXIT_USER_ERROR = 2
EXIT_INTERRUPTED = 130


class UserError(Exception):
    """A problem the user can fix; the message names the bad value and what to do."""


def one_line(err: BaseException, limit: int | None = 160) -> str:
    """The first line of an exception's message, at most `limit` characters (library errors
    often span many lines); `limit=None` keeps the whole line."""
    text = str(err).strip()
    line = text.splitlines()[0] if text else type(err).__name__
    return line if limit is None or len(line) <= limit else line[:limit - 1] + "…"


class ArgumentParser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block) and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USER_ERROR, f"error: {message} (see {self.prog} --help)\n")


@contextlib.contextmanager
def reading_input() -> Iterator[None]:
    """Validation errors of configs, grids and flags (ValueError, FileNotFoundError) inside the
    block become UserErrors; use it only around code that reads user input. Their first line is
    kept whole: it names the user's file (whatever the path's length) and what is wrong with it."""
    try:
        yield
    except (ValueError, FileNotFoundError) as err:
        raise UserError(one_line(err, limit=None)) from None


def run_command(main: Callable[[], int]) -> int:
    """Run a command's `main`: a UserError prints `error: ...` and gives status 2, Ctrl-C or
    SIGTERM gives 130 with the interruption's message; other exceptions keep their traceback
    (under jax.distributed printed, status 1)."""
    try:
        return main()
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt as stop:
        print(str(stop) or "interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception:
        if not _distributed():
            raise
        # One of several processes: leave at once (through `finish`) rather than wait minutes in
        # jax's shutdown barrier for the others, which wait for this one in their next collective.
        traceback.print_exc()
        return EXIT_FAILED


def _distributed() -> bool:
    """Whether this process is one of several under jax.distributed (without importing JAX)."""
    jax = sys.modules.get("jax")
    return jax is not None and jax.distributed.is_initialized()


class MainThreadOnly:
    """A text stream that passes on what the main thread writes and drops other threads' writes;
    everything else (fileno, encoding, isatty...) is the wrapped stream's."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        if threading.current_thread() is threading.main_thread():
            return self._stream.write(text)
        return len(text)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


@contextlib.contextmanager
def only_main_thread_output() -> Iterator[None]:
    """Inside the block, drop what other threads write to stderr; if the block raises, keep
    dropping it (the command is about to end with a one-line error). Around checkpoint reads:
    when one read fails, TensorStore's reads still in flight finish into orbax's closed event
    loop and print 'Event loop is closed' tracebacks from their threads, before or after the
    error (seen in CI)."""
    stream = sys.stderr
    sys.stderr = MainThreadOnly(stream)
    yield
    sys.stderr = stream


def finish(code: int) -> NoReturn:
    """End a command's process with `code`. A failed command leaves at once, after flushing its
    output, so threads of orbax / TensorStore still winding down after a failed checkpoint read
    cannot print an 'Event loop is closed' traceback after the one-line error (seen in CI);
    a command that succeeded exits normally."""
    if code:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(0)

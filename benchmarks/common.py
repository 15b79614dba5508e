"""Helpers shared by the benchmark scripts: device description, timing, table printing."""

from __future__ import annotations

import json
import platform
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import jax


def device_info() -> dict[str, str]:
    """Card, JAX version and commit of this measurement."""
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, check=False).stdout.strip()
    except OSError:
        commit = ""
    dev = jax.devices()[0]
    return {"device": f"{dev.platform}:{dev.device_kind}", "jax": jax.__version__,
            "python": platform.python_version(), "commit": commit or "unknown",
            "date": time.strftime("%Y-%m-%d")}


def timed(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    """(first-call seconds incl. compile, median seconds of `repeats` further calls)."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t0)
    times.sort()
    return first, times[len(times) // 2]


def print_table(rows: list[dict], columns: list[str]) -> None:
    """Markdown table of `rows` restricted to `columns`."""
    def fmt(v):
        return f"{v:,.4g}" if isinstance(v, float) else f"{v:,}" if isinstance(v, int) else str(v)
    print("| " + " | ".join(columns) + " |")
    print("|" + "---|" * len(columns))
    for r in rows:
        print("| " + " | ".join(fmt(r.get(c, "")) for c in columns) + " |")


def write_json(path: str | None, payload: dict) -> None:
    """Write results to `path` if given."""
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(payload, indent=2))

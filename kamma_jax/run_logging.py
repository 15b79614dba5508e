"""Per-chunk metrics to CSV and TensorBoard, and reading them back."""

from __future__ import annotations

import csv
import io
import shutil
from pathlib import Path
from typing import Any

import numpy as np
from tensorboardX import SummaryWriter

from kamma_jax.rundir import RunDir, write_text

SKIP = ("first_nonfinite", "params_finite")


class MetricsLog:
    """Appends one CSV row per agent per chunk and mirrors the scalars to TensorBoard.

    Rows after chunk `keep_until` (those of chunks a resumed run trains again) are dropped, so no
    chunk appears twice; starting from chunk 0 also drops the TensorBoard events.
    """

    def __init__(self, run_dir: Path, labels: list[str], keep_until: int):
        run = RunDir(run_dir)
        self.path = run.metrics
        self.labels = labels
        kept = [r for r in read_rows(self.path) if int(r["chunk"]) <= keep_until]
        if kept:
            out = io.StringIO()
            w = csv.DictWriter(out, fieldnames=list(kept[0]))
            w.writeheader()
            w.writerows(kept)
            write_text(self.path, out.getvalue())
        else:
            self.path.unlink(missing_ok=True)
            shutil.rmtree(run.tb, ignore_errors=True)
        self.tb = SummaryWriter(str(run.tb))

    def write(self, chunk: int, summary: dict[str, np.ndarray], extra: dict[str, float]) -> None:
        """Log chunk `chunk` (1-based) for every agent."""
        rows = []
        for i, label in enumerate(self.labels):
            row: dict[str, Any] = {"chunk": chunk, "agent": i, "label": label, **extra}
            for k, v in summary.items():
                if k not in SKIP:
                    row[k] = float(np.asarray(v)[i])
            eps = row["episodes_finished"]
            row["episode_return_true"] = row["episode_return_true_sum"] / eps if eps else np.nan
            row["episode_return_shaped"] = (row["episode_return_shaped_sum"] / eps
                                            if eps else np.nan)
            rows.append(row)
            for k, v in row.items():
                if isinstance(v, float) and np.isfinite(v) and k != "chunk":
                    self.tb.add_scalar(f"{label}/{k}", v, int(row["env_steps"]))
        new = not self.path.exists()
        with self.path.open("a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            if new:
                w.writeheader()
            w.writerows(rows)
        self.tb.flush()

    def close(self) -> None:
        self.tb.close()


def read_rows(path: Path) -> list[dict[str, str]]:
    """The complete rows of a metrics CSV (none if it is missing); a row cut short by a crash
    while it was appended is left out."""
    if not Path(path).is_file():
        return []
    with Path(path).open(newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    return [r for r in rows if None not in r.values() and None not in r
            and r.get("chunk", "").isdigit()]


def history(path: Path, num_agents: int) -> list[dict[str, np.ndarray]]:
    """Per agent, each numeric column as an array over chunks."""
    rows = read_rows(path)
    out = []
    for i in range(num_agents):
        mine = [r for r in rows if int(r["agent"]) == i]
        cols = {}
        for k in (mine[0] if mine else {}):
            if k != "label":
                cols[k] = np.array([float(r[k]) if r[k] not in ("", "nan") else np.nan
                                    for r in mine])
        out.append(cols)
    return out

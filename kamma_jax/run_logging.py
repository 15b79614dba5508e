"""Per-chunk metrics to CSV and TensorBoard, and reading them back."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np
from tensorboardX import SummaryWriter

SKIP = ("first_nonfinite", "params_finite")


class MetricsLog:
    """Appends one CSV row per agent per chunk and mirrors the scalars to TensorBoard."""

    def __init__(self, run_dir: Path, labels: list[str], resume_chunk: int | None):
        self.path = run_dir / "metrics.csv"
        self.labels = labels
        if resume_chunk is not None and self.path.exists():
            rows = read_rows(self.path)
            kept = [r for r in rows if int(r["chunk"]) <= resume_chunk]
            self._rewrite(kept)
        elif self.path.exists():
            self.path.unlink()
        self.tb = SummaryWriter(str(run_dir / "tb"))

    def _rewrite(self, rows: list[dict[str, str]]) -> None:
        if not rows:
            self.path.unlink()
            return
        with self.path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)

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
    """All rows of a metrics CSV."""
    with Path(path).open(newline="") as f:
        return list(csv.DictReader(f))


def history(path: Path, num_agents: int) -> list[dict[str, np.ndarray]]:
    """Per agent, each numeric column as an array over chunks."""
    rows = read_rows(path) if Path(path).exists() else []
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

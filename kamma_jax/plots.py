"""Figures of a grid's results: error and smoothness against speed, torque, reward and
policy-change curves, expert probability, curriculum progress and the learner-vs-Controller
probe error against episodes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from kamma_jax.run_logging import history  # noqa: E402

WHEELS = ("fl", "rl", "fr", "rr")


def _learners(names: list[str]) -> list[str]:
    return [n for n in names if n != "controller"]


def _seed_histories(results: dict[str, Any], out: Path, name: str) -> list[dict[str, np.ndarray]]:
    """The training metrics of each seed of variant `name`, read from its pack's metrics.csv (a
    merged grid's seeds may come from several packs: `seed_run_dirs`, kamma_jax.merge)."""
    r = results["variants"][name]
    dirs = r.get("seed_run_dirs", [r["run_dir"]] * len(r["agents"]))
    hist = {d: history(out / d / "metrics.csv",
                       max(j for dj, j in zip(dirs, r["agents"], strict=True) if dj == d) + 1)
            for d in dict.fromkeys(dirs)}
    return [hist[d][j] for d, j in zip(dirs, r["agents"], strict=True)]


def speed_curves(results: dict[str, Any], names: list[str], metric: str, path: Path) -> None:
    """Metric against commanded speed: mean per variant (thick), each seed (thin), references."""
    v = np.asarray(results["commands"], float)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, n in enumerate(_learners(names)):
        vals = np.asarray(results["variants"][n][metric], float)
        color = f"C{i}"
        for seed_vals in vals:
            ax.plot(v, seed_vals, color=color, alpha=0.25, lw=0.8)
        ax.plot(v, vals.mean(0), color=color, lw=2, label=n)
    ax.plot(v, results["controller"][metric], "k--", lw=2, label="Controller")
    if metric == "tracking_error":
        ax.plot(v, results["full_torque_bound"], "k:", lw=2, label="full-torque bound")
    ax.set_xlabel("commanded speed v_cmd (m/s)")
    ax.set_ylabel({"tracking_error": "tracking error (m/s)",
                   "smoothness": "smoothness (N²m²)"}.get(metric, metric))
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def training_curves(results: dict[str, Any], out: Path, names: list[str], path: Path,
                    kind: str) -> None:
    """kind='torque': per-wheel mean torque; kind='reward': shaped vs true reward per step."""
    names = _learners(names)
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 2.3 * len(names)), squeeze=False,
                             sharex=True)
    for ax, n in zip(axes[:, 0], names, strict=True):
        mine = _seed_histories(results, out, n)
        x = mine[0]["episodes"]
        keys = ([f"torque_{w}" for w in WHEELS] if kind == "torque"
                else ["reward_true", "reward_shaped"])
        for i, k in enumerate(keys):
            y = np.mean([h[k] for h in mine], axis=0)
            ax.plot(x, y, color=f"C{i}", label=k.replace("torque_", "wheel "))
        ax.set_title(n, fontsize=9)
        ax.grid(alpha=0.3)
        ax.set_ylabel("N·m" if kind == "torque" else "reward / step")
    axes[0, 0].legend(fontsize=7, ncol=4)
    axes[-1, 0].set_xlabel("training episodes (all envs)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def chatter_curves(results: dict[str, Any], out: Path, names: list[str], path: Path) -> None:
    """`policy_change` (the noise-free policy's squared action change from a training state to
    its successor) against episodes, log scale: mean per variant (thick), each seed (thin), so a
    seed that starts to chatter shows where it starts."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, n in enumerate(_learners(names)):
        mine = _seed_histories(results, out, n)
        if "policy_change" not in mine[0]:
            continue
        ys = np.array([h["policy_change"] for h in mine], float)
        for y in ys:
            ax.plot(mine[0]["episodes"], y, color=f"C{i}", alpha=0.3, lw=0.8)
        ax.plot(mine[0]["episodes"], ys.mean(0), color=f"C{i}", lw=2, label=n)
    if ax.lines:
        ax.set_yscale("log")
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "no policy_change in these runs' metrics.csv", ha="center",
                transform=ax.transAxes)
    ax.set_xlabel("training episodes (all envs)")
    ax.set_ylabel("policy change per step\n(actor units², summed over wheels)")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def handover_curves(results: dict[str, Any], out: Path, names: list[str], path: Path) -> None:
    """Expert probability p (chunk mean), curriculum progress and, with probe pairs, the
    learner's probe tracking error over the Controller's on the same commands, against training
    episodes: mean per variant (thick), each seed (thin)."""
    names = _learners(names)
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    for i, n in enumerate(names):
        mine = _seed_histories(results, out, n)
        x = mine[0]["episodes"]
        curves = {key: np.array([h[key] for h in mine], float)
                  for key in ("expert_weight", "curriculum_progress") if key in mine[0]}
        if "probe_error_learner" in mine[0]:
            with np.errstate(divide="ignore", invalid="ignore"):
                curves["probe_ratio"] = np.array(
                    [np.asarray(h["probe_error_learner"], float)
                     / np.asarray(h["probe_error_controller"], float) for h in mine])
        for ax, key in zip(axes, ("expert_weight", "curriculum_progress", "probe_ratio"),
                           strict=True):
            ys = curves.get(key)
            if ys is None or not np.isfinite(ys).any():
                continue
            for y in ys:
                ax.plot(x, y, color=f"C{i}", alpha=0.25, lw=0.8)
            ax.plot(x, np.nanmean(ys, 0), color=f"C{i}", lw=2, label=n)
    axes[0].set_ylabel("expert probability p")
    axes[1].set_ylabel("curriculum progress")
    axes[2].set_ylabel("probe error,\nlearner / Controller")
    axes[2].axhline(1.0, color="k", ls="--", lw=1)
    axes[2].set_xlabel("training episodes (all envs)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def grid_figures(results: dict[str, Any], tables: dict[str, list[str]], out: Path) -> list[Path]:
    """All PNGs of a grid: per table, error and smoothness curves; torque, reward, hand-over and
    policy-change curves."""
    made = []
    for table, names in tables.items():
        tag = table.replace(".", "_")
        for metric in ("tracking_error", "smoothness"):
            p = out / f"table{tag}_{metric}.png"
            speed_curves(results, names, metric, p)
            made.append(p)
        for kind in ("torque", "reward"):
            p = out / f"table{tag}_{kind}_training.png"
            training_curves(results, out, names, p, kind)
            made.append(p)
        p = out / f"table{tag}_handover.png"
        handover_curves(results, out, names, p)
        made.append(p)
        p = out / f"table{tag}_chatter_training.png"
        chatter_curves(results, out, names, p)
        made.append(p)
    return made

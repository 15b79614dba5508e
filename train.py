"""Train kamma_jax agents: `python train.py --algo kamma --curriculum gv --num-envs 256`.

Every flag sets one config field (shown in brackets); `--set section.field=value` sets any
other. Values come from, in order: the field defaults, `--config FILE`, the flags, `--set`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from kamma_jax import config as C

FLAGS = {
    "algo": ("agent.algo", str), "curriculum": ("curriculum.kind", str),
    "num_envs": ("train.num_envs", int), "action_dim": ("task.action_dim", int),
    "replay_capacity": ("agent.replay_capacity", int), "episodes": ("train.episodes", int),
    "seeds": ("train.num_seeds", int), "seed": ("train.seed", int),
    "updates_per_step": ("agent.updates_per_step", int), "name": ("name", str),
}


def parser() -> argparse.ArgumentParser:
    helps = C.field_help()
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", help="YAML experiment file (see configs/); default: field defaults")
    for flag, (field, typ) in FLAGS.items():
        choices = {"agent.algo": C.ALGOS, "curriculum.kind": C.CURRICULA,
                   "task.action_dim": (1, 2, 4)}.get(field)
        ap.add_argument(f"--{flag.replace('_', '-')}", dest=flag, type=typ, choices=choices,
                        help=f"{helps[field]} [{field}]")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="override any config field, e.g. --set agent.tau=0.005 (repeatable)")
    ap.add_argument("--run-dir", help="where to write the run (default: runs/<name>)")
    ap.add_argument("--resume", metavar="RUN_DIR",
                    help="continue RUN_DIR from its latest checkpoint with its saved config "
                         "(only --episodes may grow)")
    ap.add_argument("--overwrite", action="store_true",
                    help="replace an existing run in --run-dir")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def resolve(args: argparse.Namespace) -> C.ExperimentConfig:
    """The config the flags describe (validated)."""
    if args.resume:
        base = C.load(Path(args.resume) / "config.yaml")
    else:
        base = C.load(args.config) if args.config else C.ExperimentConfig()
    sets = [f"{FLAGS[k][0]}={v}" for k, v in vars(args).items() if k in FLAGS and v is not None]
    cfg = C.override(base, sets + args.set)
    if args.algo and not args.name and not args.config and not args.resume:
        cfg = C.override(cfg, [f"name={cfg.agent.algo}"
                               + (f"-{cfg.curriculum.kind}" if cfg.curriculum.kind != "none"
                                  else "")])
    return cfg


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        cfg = resolve(args)
    except (ValueError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    from kamma_jax import runner  # imports JAX and MuJoCo: only after the config is valid

    run_dir = Path(args.resume or args.run_dir or Path("runs") / cfg.name)
    try:
        summary = runner.train(runner.single(cfg), run_dir, resume=bool(args.resume),
                               overwrite=args.overwrite, progress=not args.no_progress)
    except KeyboardInterrupt as stop:
        print(stop if str(stop) else f"interrupted; resume with python train.py --resume {run_dir}",
              file=sys.stderr)
        return 130
    except runner.RunError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    ev = summary.get("eval")
    print(f"done: {run_dir} — {summary['env_steps_per_s']:,.0f} env steps/s, compile "
          f"{summary['compile_s']:.1f} s" + (f", ramp tracking error {ev['tracking_error']['mean']:.4f}"
                                              f" ± {ev['tracking_error']['std']:.4f} m/s" if ev else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Train kamma_jax agents: `python train.py --algo kamma --curriculum gv --num-envs 256`.

Every flag sets one config field (shown in brackets); `--set section.field=value` sets any
other. Values come from, in order: the field defaults, `--config FILE`, the flags, `--set`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # importing the config imports JAX and MuJoCo; main does it when needed
    from kamma_jax.config import ExperimentConfig

FLAGS = {
    "algo": ("agent.algo", str), "curriculum": ("curriculum.kind", str),
    "num_envs": ("train.num_envs", int), "action_dim": ("task.action_dim", int),
    "replay_capacity": ("agent.replay_capacity", int), "episodes": ("train.episodes", int),
    "seeds": ("train.num_seeds", int), "seed": ("train.seed", int),
    "updates_per_step": ("agent.updates_per_step", int), "name": ("name", str),
}

EPILOG = """\
while it runs: a line per phase (compiling, with its time; training; evaluating), and a progress
bar per chunk of iterations: `env steps/s` = environment steps per second over all agents and
envs in the last chunk; `reward` = mean true (unshaped) reward per env step in the last chunk
(at best task.bonus, 0.2: no error, inside the tolerance); `expert p` = the expert weight p_t of the schedule
(1: the expert drives every step, 0: the agent alone). The ETA leaves out compilation.

exit status: 0 done (or the run was already complete); 1 training diverged (the message names
the quantity, iteration and agent); 2 a bad value or a run directory in the wrong state (one line
says which and what to do); 130 stopped by Ctrl-C or SIGTERM (resume with --resume RUN_DIR).
"""


def parser() -> argparse.ArgumentParser:
    from kamma_jax import config as C
    from kamma_jax.errors import ArgumentParser

    helps = C.field_help()
    ap = ArgumentParser(prog="train.py", description=__doc__, epilog=EPILOG,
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
                    help="continue RUN_DIR with its saved config, from wherever it stopped; "
                         "--episodes N with a larger N trains it longer; a finished run is left "
                         "as it is")
    ap.add_argument("--overwrite", action="store_true",
                    help="replace an existing run in --run-dir")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    from kamma_jax import distributed

    distributed.add_flags(ap)
    return ap


def resolve(args: argparse.Namespace) -> ExperimentConfig:
    """The config the flags describe (validated); a run's saved config under --resume."""
    from kamma_jax import config as C
    from kamma_jax.errors import UserError
    from kamma_jax.rundir import RunDir, read_variants

    if args.resume:
        clash = [f for f, given in (("--config", args.config), ("--run-dir", args.run_dir),
                                    ("--overwrite", args.overwrite)) if given]
        if clash:
            raise UserError(f"--resume continues {args.resume} with its saved config in its own "
                            f"folder; drop {', '.join(clash)}")
        base = read_variants(RunDir(args.resume))[0].cfg
    else:
        base = C.load(args.config) if args.config else C.ExperimentConfig()
    sets = [f"{FLAGS[k][0]}={v}" for k, v in vars(args).items() if k in FLAGS and v is not None]
    cfg = C.override(base, sets + args.set)
    if args.algo and not args.name and not args.config and not args.resume:
        cfg = C.override(cfg, [f"name={cfg.agent.algo}"
                               + (f"-{cfg.curriculum.kind}" if cfg.curriculum.kind != "none"
                                  else "")])
    return cfg


def done_line(run_dir: Path, summary: dict[str, Any]) -> str:
    """The closing line: where, how fast, and the ramp tracking error when evaluated."""
    parts = []
    if summary.get("env_steps_per_s"):
        parts.append(f"{summary['env_steps_per_s']:,.0f} env steps/s")
    if summary.get("compile_s") is not None:
        parts.append(f"compile {summary['compile_s']:.1f} s")
    te = (summary.get("eval") or {}).get("tracking_error")
    if te:
        parts.append(f"ramp tracking error {te['mean']:.4f} ± {te['std']:.4f} m/s")
    if summary.get("warnings"):
        parts.append(f"{len(summary['warnings'])} warning(s) in summary.json: "
                     + summary["warnings"][0])
    return f"done: {run_dir} — " + ", ".join(parts)


def _main(argv: list[str] | None) -> int:
    from kamma_jax import distributed
    from kamma_jax.errors import EXIT_DIVERGED, reading_input

    args = parser().parse_args(argv)
    distributed.initialize(args)
    with reading_input():
        cfg = resolve(args)
    from kamma_jax import packs, runner  # builds on JAX and MuJoCo: only once the config is valid

    run_dir = Path(args.resume or args.run_dir or Path("runs") / cfg.name)
    try:
        summary = runner.train(packs.single(cfg), run_dir, resume=bool(args.resume),
                               overwrite=args.overwrite, progress=not args.no_progress)
    except runner.DivergenceError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_DIVERGED
    if distributed.primary():
        print(done_line(run_dir, summary))
    return 0


def main(argv: list[str] | None = None) -> int:
    """The command line; user errors give one line and status 2 (see EPILOG)."""
    from kamma_jax.errors import run_command

    return run_command(lambda: _main(argv))


if __name__ == "__main__":
    try:
        code = main()
    except KeyboardInterrupt:  # Ctrl-C while JAX and MuJoCo are still being imported
        print("interrupted before the run started", file=sys.stderr)
        sys.exit(130)
    from kamma_jax.errors import finish

    finish(code)

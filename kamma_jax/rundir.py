"""The run-directory layout in one place: what a run directory holds and how it is read.

    RUN_DIR/variants.yaml   variants (name, seeds, resolved config) the run trains
            config.yaml     the first variant's resolved config (what `--resume` starts from)
            metrics.csv     one row per agent per chunk; tb/ the same as TensorBoard events
            checkpoints/N/  orbax checkpoint of the whole training state after chunk N
            policy/         the final policies (orbax, stacked over agents); policy.json
            eval.json       the SPEC §7 evaluation
            summary.json    written last: a run directory with it has finished

Every file is written whole or not at all (a temporary file renamed into place), so an
interruption never leaves a half-written one. Nothing here imports JAX or MuJoCo.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from kamma_jax import config as C
from kamma_jax.errors import UserError, one_line


@dataclass(frozen=True)
class Variant:
    """One named configuration trained with several seeds."""

    name: str
    cfg: C.ExperimentConfig
    seeds: tuple[int, ...]


@dataclass(frozen=True)
class RunDir:
    """Paths of one run directory."""

    root: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", Path(self.root))

    variants = property(lambda self: self.root / "variants.yaml")
    config = property(lambda self: self.root / "config.yaml")
    metrics = property(lambda self: self.root / "metrics.csv")
    tb = property(lambda self: self.root / "tb")
    checkpoints = property(lambda self: self.root / "checkpoints")
    policy = property(lambda self: self.root / "policy")
    policy_info = property(lambda self: self.root / "policy.json")
    eval = property(lambda self: self.root / "eval.json")
    summary = property(lambda self: self.root / "summary.json")

    def is_run(self) -> bool:
        """Whether a run was started here."""
        return self.variants.is_file()


def write_text(path: Path, text: str) -> None:
    """Write `path` whole or not at all: a temporary file in the same folder, then a rename."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_json(path: Path, obj: Any) -> None:
    write_text(path, json.dumps(obj, indent=1, default=str))


def read_json(path: Path) -> dict[str, Any] | None:
    """A JSON file's content, or None if it is missing or unreadable."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def write_variants(run: RunDir, variants: list[Variant]) -> None:
    """variants.yaml and config.yaml (the first variant's config)."""
    dump = [{"name": v.name, "seeds": list(v.seeds), "config": C.to_dict(v.cfg)} for v in variants]
    write_text(run.variants, yaml.safe_dump(dump, sort_keys=False))
    write_text(run.config, yaml.safe_dump(C.to_dict(variants[0].cfg), sort_keys=False))


ADDED_FIELDS = {"agent": {"fine_inputs": 0.0, "smooth_temporal": 0.0}}
"""Fields whose default changed after runs were stored without them: their value before the
field existed, which a stored config that lacks them trained with (not today's default)."""


def _as_stored(config: dict[str, Any]) -> dict[str, Any]:
    """`config` with the fields it predates set to what it trained with (ADDED_FIELDS)."""
    return {**config, **{section: {**fields, **config.get(section, {})}
                         for section, fields in ADDED_FIELDS.items()}}


def read_variants(run: RunDir) -> list[Variant]:
    """The variants a run directory trains; a UserError says why it cannot be read."""
    if not run.root.is_dir():
        raise UserError(f"{run.root} does not exist; train a run first (python train.py ...)")
    if not run.is_run():
        raise UserError(f"{run.root} is not a run directory (it has no variants.yaml); pass the "
                        "folder train.py wrote, e.g. runs/kamma-gv")
    try:
        return [Variant(d["name"], C.from_dict(_as_stored(d["config"])), tuple(d["seeds"]))
                for d in yaml.safe_load(run.variants.read_text())]
    except (yaml.YAMLError, ValueError, KeyError, TypeError) as err:
        raise UserError(f"{run.variants} is unreadable ({one_line(err)}); the run cannot be "
                        "continued or loaded") from None

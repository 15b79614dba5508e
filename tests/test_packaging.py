"""What `pip install` puts into site-packages: the project's own package name only."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_the_wheel_installs_only_kamma_jax_with_the_robot_inside(tmp_path):
    source = tmp_path / "src"  # setuptools builds in the source tree: keep the checkout clean
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(
        ".git", ".venv", ".whl", "build", "runs", "results", "*.egg-info", "__pycache__"))
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(tmp_path), str(source)], check=True, capture_output=True)
    (wheel,) = tmp_path.glob("kamma_jax-*.whl")
    archive = zipfile.ZipFile(wheel)
    roots = {name.split("/")[0] for name in archive.namelist()}
    assert {root for root in roots if not root.endswith(".dist-info")} == {"kamma_jax"}
    assert {"kamma_jax/envs/skid_steer.py", "kamma_jax/trainer.py"} <= set(archive.namelist())
    top_level = next(n for n in archive.namelist() if n.endswith(".dist-info/top_level.txt"))
    assert archive.read(top_level).decode().split() == ["kamma_jax"]

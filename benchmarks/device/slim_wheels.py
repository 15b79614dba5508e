"""Shrink `.whl/` so the device call's 64 MiB transfer limit fits the repo and the wheels.

The job needs neither the MuJoCo viewer's wheels (studio, OpenGL, GLFW) nor MJX's 6.5 MB of
test models; both are moved out of the way, so the tree plus `.whl` stays under the limit
as `results/` grows. Run after `../shared/device-wheels.sh`.
"""

import argparse
import shutil
import zipfile
from pathlib import Path

VIEWER = ("mujoco_studio", "pyopengl", "PyOpenGL", "glfw")
TEST_DATA = "mujoco/mjx/test_data/"


def strip_test_data(wheel: Path) -> int:
    """Rewrite an MJX wheel without its test models (and their RECORD lines); bytes saved."""
    before = wheel.stat().st_size
    tmp = wheel.with_suffix(".tmp")
    with zipfile.ZipFile(wheel) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if info.filename.startswith(TEST_DATA):
                continue
            data = src.read(info.filename)
            if info.filename.endswith(".dist-info/RECORD"):
                data = b"\n".join(line for line in data.split(b"\n")
                                  if not line.startswith(TEST_DATA.encode()))
            dst.writestr(info, data)
    tmp.replace(wheel)
    return before - wheel.stat().st_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--wheels", type=Path, default=Path(".whl"), help="wheel folder")
    parser.add_argument("--aside", type=Path, default=Path("../.whl-viewer"),
                        help="where the viewer's wheels go: outside the repo, or the call carries them")
    args = parser.parse_args()
    for wheel in sorted(args.wheels.glob("*.whl")):
        if wheel.name.startswith(VIEWER):
            args.aside.mkdir(parents=True, exist_ok=True)
            shutil.move(wheel, args.aside / wheel.name)
            print(f"moved aside {wheel.name}")
        elif wheel.name.startswith("mujoco_mjx"):
            print(f"{wheel.name}: {strip_test_data(wheel) / 1e6:.1f} MB of test models removed")
    total = sum(w.stat().st_size for w in args.wheels.glob("*.whl"))
    print(f"{args.wheels}: {total / 1e6:.1f} MB")


if __name__ == "__main__":
    main()

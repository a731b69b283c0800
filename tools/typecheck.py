"""`make test`'s type check: mypy over zccm/ and the application it ships (algorithms/,
components/, interfaces/, sim/), which installs as zccm.algorithms, zccm.components, ...

pyproject.toml maps those folders into the zccm package, an import hook mypy cannot follow,
so the check runs on a tree of links laid out as the installed package; its paths are
turned back into the repository's in what mypy prints.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
APPLICATION = ("algorithms", "components", "interfaces", "sim")


def main() -> int:
    folder = ROOT / "build" / "typecheck"  # at one place, so that mypy's cache is reused
    package = folder / "zccm"
    shutil.rmtree(package, ignore_errors=True)
    package.mkdir(parents=True)
    for entry in (ROOT / "zccm").iterdir():
        if entry.name != "__pycache__":
            (package / entry.name).symlink_to(entry)
    for name in APPLICATION:
        (package / name).symlink_to(ROOT / name)
    result = subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"),
         "--cache-dir", str(ROOT / "build" / "mypy_cache"), "--python-executable",
         sys.executable, "zccm"],
        cwd=folder, capture_output=True, text=True)
    output = result.stdout + result.stderr
    for name in APPLICATION:
        output = output.replace(f"zccm/{name}/", f"{name}/")
    print(output, end="")
    return result.returncode


if __name__ == "__main__":
    sys.exit(main())

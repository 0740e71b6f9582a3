"""Running ``photogeom`` as in a light install (``pip install photogeom``): the extras'
modules made unimportable in a fresh interpreter, which fails if one is imported anyway."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Runs ``photogeom ARGS`` with the extras' modules made unimportable.
LIGHT = """
import sys
BLOCKED = set(sys.argv[1].split(","))

class Refuse:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None

sys.meta_path.insert(0, Refuse())
from photogeom.cli import main
code = main(sys.argv[2:])
leaked = sorted(m for m in sys.modules if m.partition(".")[0] in BLOCKED)
assert not leaked, leaked
sys.exit(code)
"""


def run_light(
    args: Iterable[str], blocked: Iterable[str], cwd: Path = ROOT
) -> subprocess.CompletedProcess[str]:
    """``photogeom ARGS`` with the top-level modules ``blocked`` unimportable."""
    return subprocess.run(
        [sys.executable, "-c", LIGHT, ",".join(blocked), *map(str, args)],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
        cwd=cwd,
    )

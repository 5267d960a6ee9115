"""Capture what every shipped scene shows, to compare a refactor's outputs byte for byte.

For each ``scenes/*.yaml`` it writes ``NAME.json`` (``ecs-anim inspect --time 2 --json``) and
``NAME.png`` (``ecs-anim render --time 1``) into a folder; ``--compare A B`` then lists the
files that differ between two such folders and exits 1 if any do.

    python tools/capture_outputs.py /tmp/before        # on the old code
    python tools/capture_outputs.py /tmp/after         # on the new code
    python tools/capture_outputs.py --compare /tmp/before /tmp/after
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CLI = [sys.executable, "-m", "ecs_anim.cli"]


def capture(folder: Path) -> None:
    """Write NAME.json and NAME.png of every shipped scene into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    for scene in sorted((ROOT / "scenes").glob("*.yaml")):
        inspected = subprocess.run([*CLI, "inspect", str(scene), "--time", "2", "--json"],
                                   capture_output=True, check=True)
        (folder / f"{scene.stem}.json").write_bytes(inspected.stdout)
        subprocess.run([*CLI, "render", str(scene), "--time", "1", "-o", str(folder / f"{scene.stem}.png")],
                       capture_output=True, check=True)
        print(f"{scene.stem}: captured", flush=True)


def compare(before: Path, after: Path) -> int:
    """Print every file that differs or is missing between the two folders; 1 if any."""
    names = sorted({p.name for p in before.iterdir()} | {p.name for p in after.iterdir()})
    differ = [n for n in names if not (before / n).exists() or not (after / n).exists()
              or (before / n).read_bytes() != (after / n).read_bytes()]
    for name in differ:
        print(f"differs: {name}")
    print(f"{len(names) - len(differ)} of {len(names)} files byte-identical")
    return 1 if differ else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--compare", action="store_true", help="compare two captured folders")
    args = parser.parse_args()
    if args.compare:
        return compare(*args.folders)
    capture(args.folders[0])
    return 0


if __name__ == "__main__":
    sys.exit(main())

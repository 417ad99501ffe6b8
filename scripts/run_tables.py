"""Keep a run's tables without its checkpoints, and put them back: what lets a long
experiment resume on another checkout (runs/ is not committed; the tables are small).

    python scripts/run_tables.py save RUN_DIR DEST [--walls FILE]
    python scripts/run_tables.py restore DEST RUN_DIR [--walls FILE]

``save`` copies the run's top-level files (not its writer's lease) and every *finished*
cell (one with all of its tables, as the runner decides) without the Tune experiments
(``tune/``: checkpoints and trial logs), replacing DEST. A cell that is still training is
left out, so a resumed run trains it again from the start, not from checkpoints that are
not there. ``--walls`` copies ``reproduce.sh``'s wall-time record along; an invocation still
running is closed at the time of the save (the work after it is not kept). ``restore``
copies DEST back to RUN_DIR, which must not exist. The report (``ctxtree report``) needs
only the tables.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

from ctxtree.run_dir import CELL_TABLES, LEASE_FILE

WALLS = "walls"


def _is_finished_cell(path: Path) -> bool:
    return path.is_dir() and all((path / table).exists() for table in CELL_TABLES)


def save(run_dir: Path, dest: Path, walls: Path | None) -> int:
    """Copy the run's tables into ``dest``; returns the number of finished cells kept."""
    if not (run_dir / "job.json").exists():
        sys.exit(f"{run_dir}: not a run directory (no job.json)")
    tmp = dest.with_name(dest.name + ".saving")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for item in run_dir.iterdir():
        if item.is_file() and item.name != LEASE_FILE:  # who writes the run is not a table
            shutil.copy2(item, tmp / item.name)
    cells = [c for c in sorted((run_dir / "cells").glob("*")) if _is_finished_cell(c)]
    for cell in cells:
        shutil.copytree(cell, tmp / "cells" / cell.name, ignore=shutil.ignore_patterns("tune"))
    if walls is not None and walls.exists():
        lines = walls.read_text().splitlines()
        if lines and lines[-1].startswith("start"):
            lines.append(f"killed {int(time.time())} -")
        (tmp / WALLS).write_text("\n".join(lines) + "\n")
    shutil.rmtree(dest, ignore_errors=True)
    tmp.rename(dest)  # the earlier copy is replaced only by a complete one
    return len(cells)


def restore(dest: Path, run_dir: Path, walls: Path | None) -> None:
    """Copy saved tables back into a new ``run_dir`` (and the wall-time record)."""
    if run_dir.exists():
        sys.exit(f"{run_dir}: exists; restore only into a new run directory")
    shutil.copytree(dest, run_dir, ignore=shutil.ignore_patterns(WALLS))
    if walls is not None and (dest / WALLS).exists() and not walls.exists():
        shutil.copy2(dest / WALLS, walls)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=["save", "restore"])
    parser.add_argument("source", type=Path)
    parser.add_argument("target", type=Path)
    parser.add_argument("--walls", type=Path, default=None)
    args = parser.parse_args()
    if args.action == "save":
        kept = save(args.source, args.target, args.walls)
        print(f"{args.source} -> {args.target}: {kept} finished cell(s), no checkpoints")
    else:
        restore(args.source, args.target, args.walls)
        print(f"{args.source} -> {args.target}: restored")


if __name__ == "__main__":
    main()

"""`load_runs(dir)`: every run's metrics under a folder as one pandas DataFrame.

Why no path parsing: every metrics.jsonl row names its task, method and seed
(crates/learn/src/core/record.rs), so the frame is the rows themselves plus the run's directory.
Runs are found as `s2v report` finds them (crates/exp/src/runs.rs): a folder holding both
meta.json and metrics.jsonl is a run; `checkpoints/` and `report/` folders are not searched.
"""

from __future__ import annotations

import json
from pathlib import Path

REQUIRED = ("task", "method", "seed", "env_steps")


def _run_dirs(root: Path) -> list[Path]:
    out, stack = [], [root]
    while stack:
        d = stack.pop()
        if (d / "meta.json").is_file() and (d / "metrics.jsonl").is_file():
            out.append(d)
            continue
        for p in sorted(d.iterdir()):
            if p.is_dir() and p.name not in ("checkpoints", "report"):
                stack.append(p)
    return sorted(out)


def load_runs(root: str | Path):
    """A DataFrame of every metrics row of every run under `root` (one run directory works
    too), with `task`, `method`, `seed` and `run_dir` columns. A malformed line is an error
    naming file and line; a folder without runs is an error, not an empty frame."""
    try:
        import pandas as pd
    except ImportError as e:
        raise ImportError("s2v.load_runs needs pandas: `pip install pandas`") from e
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root} is not a folder")
    rows = []
    dirs = _run_dirs(root)
    for d in dirs:
        path = d / "metrics.jsonl"
        with path.open() as f:
            for number, line in enumerate(f, 1):
                if not line.strip():
                    continue
                try:
                    row = json.loads(line)
                except ValueError as e:
                    raise ValueError(f"{path}:{number}: not JSON: {e}") from e
                missing = [k for k in REQUIRED if k not in row]
                if missing:
                    raise ValueError(f"{path}:{number}: missing {', '.join(missing)}")
                row["run_dir"] = str(d)
                rows.append(row)
    if not dirs:
        raise FileNotFoundError(f"no runs under {root} (a run is a folder with meta.json and metrics.jsonl)")
    frame = pd.DataFrame(rows)
    first = ["task", "method", "seed", "env_steps"]
    return frame[first + [c for c in frame.columns if c not in first]]

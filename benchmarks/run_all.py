"""Run every benchmark in turn (``make bench``), one thread for numba.

Each script prints ratios measured in its own single run; see their docstrings.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCRIPTS = ("bench_pde.py", "bench_kalman.py", "bench_destination.py", "bench_episode.py",
           "bench_sweep.py")


def main() -> int:
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    failed = 0
    for name in SCRIPTS:
        path = HERE / name
        if not path.exists():
            continue
        print(f"\n=== {name} ===", flush=True)
        args = [sys.executable, str(path)]
        if name == "bench_sweep.py":
            args.append("--quick")
        failed += subprocess.run(args, env=env, check=False).returncode != 0
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

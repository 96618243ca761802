"""Cold start of a fresh `triangulang episode` on the default scene, beside the import time of
torch + mujoco alone, measured side by side in one run (issue 16).

Each repeat runs, in fresh processes: `python -c "import torch, mujoco"`, then
`triangulang episode --out DIR`; it prints both wall times, their ratio and the episode's own
stage timings (its perception `text` stage is the cold text stage).

    .venv/bin/python benchmarks/cold_start.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    exe = Path(sys.executable)
    cli = exe.with_name("triangulang")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            t_imp = _wall([str(exe), "-c", "import torch, mujoco"])
            out = Path(tmp) / f"ep{r}"
            t_ep = _wall([str(cli), "episode", "--out", str(out)])
            rec = json.loads((out / "episode.json").read_text())
            t = rec["timings_s"]
            text = t.get("perception_stages", {}).get("text", float("nan"))
            rows.append((t_imp, t_ep, text, rec["success"]))
            print(
                f"run {r}: import torch+mujoco {t_imp:.2f} s | episode {t_ep:.2f} s "
                f"({t_ep / t_imp:.2f}x) | cold text stage {text:.3f} s | episode stages: "
                + ", ".join(f"{k} {t[k]:.2f}" for k in ("parse", "capture", "perception",
                                                        "planning", "execution", "total")
                            if k in t)
                + f" | success {rec['success']}"
            )  # fmt: skip
    a = np.array([r[:3] for r in rows])
    print(
        f"median: import {np.median(a[:, 0]):.2f} s, episode {np.median(a[:, 1]):.2f} s "
        f"({np.median(a[:, 1] / a[:, 0]):.2f}x), cold text stage {np.median(a[:, 2]):.3f} s"
    )


if __name__ == "__main__":
    main()

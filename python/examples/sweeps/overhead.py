"""What a Ray sweep costs against running the same runs by hand, two at a time.

Each round runs N identical ``train-ego`` runs (one thread each) in every
arm: by hand, the release binary as two subprocesses at a time; and as a
sweep, the command a user types (``python -m tjunction.sweep SPEC``, a local
Ray with this machine's CPUs started and stopped inside it). An optional
arm, ``--python-by-hand``, runs them by hand as ``python -m tjunction``
processes (the code a sweep's task runs, without Ray). ``--worker-niceness``
adds an arm: the sweep with Ray's workers at that priority instead of Ray's
default (nice 15).
The wall time of each whole command is measured; the order of the arms
reverses every round, so a machine that changes speed between phases weighs
on all of them. Prints one line per arm, then the per-round ratios and their
medians; ``--json`` writes the rounds too.

    python python/examples/sweeps/overhead.py --binary target/release/tjunction-policies \\
        --runs 4 --samples 400000 --rounds 3 --python-by-hand

The package ``tjunction`` must be importable (its extension built in release
mode for a fair comparison: ``pip install ./python``). Run it on an idle
machine.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import tjunction
from tjunction.sweep import trainer_env


def train_args(samples: int) -> list[str]:
    # The baseline ego's stage without its validation: the same work in both arms.
    return ["--vae", "vae", "--samples", str(samples), "--eval-episodes", "0"]


def by_hand(cmd: list[str], deps: Path, root: Path, seeds: list[int], samples: int, jobs: int) -> float:
    """``cmd`` (the binary, or ``python -m tjunction``) run by hand, ``jobs`` at a time."""
    dirs = {}
    for s in seeds:  # the dependencies copied before the clock starts, as a user's checkpoints folder
        d = root / f"seed{s}"
        shutil.copytree(deps, d)
        dirs[s] = d

    def one(s: int) -> None:
        d = dirs[s]
        argv = [*cmd, "train-ego", *train_args(samples), "--name", "ego_bench", "--seed", str(s)]
        argv += ["--checkpoints", str(d), "--reports", str(d / "reports")]
        argv += ["--update-threads", "1", "--rollout-threads", "1", "--quiet"]
        # The trainer's process settings, as the binary and the sweep set them.
        env = dict(os.environ, **trainer_env())
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, env=env)

    t0 = time.perf_counter()
    with ThreadPoolExecutor(jobs) as pool:
        list(pool.map(one, seeds))
    return time.perf_counter() - t0


def by_sweep(root: Path, seeds: list[int], samples: int, niceness: str | None) -> float:
    spec = {
        "out": str(root / "out"),
        "seeds": seeds,
        "cpus_per_run": 1,
        "train": [{"name": "ego_bench", "command": "train-ego", "args": train_args(samples)}],
    }
    root.mkdir(parents=True, exist_ok=True)
    (root / "spec.json").write_text(json.dumps(spec))
    env = dict(os.environ)
    env.setdefault("RAY_AUTH_MODE", "disabled")
    if niceness is not None:  # Ray's own default for its workers is nice 15
        env["RAY_worker_niceness"] = niceness
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "tjunction.sweep", str(root / "spec.json")], check=True, env=env,
                   stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    report = json.loads((root / "out" / "sweep_report.json").read_text())
    runs = sorted(round(r["wall_s"], 1) for r in report["runs"])
    print(f"  its tasks: {runs} s; the sweep's own clock {report['wall_s']:.1f} s", flush=True)
    return wall


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--binary", default="target/release/tjunction-policies", help="the release trainer binary")
    p.add_argument("--runs", type=int, default=4, help="runs per arm (default 4)")
    p.add_argument("--samples", type=int, default=1_000_000, help="samples per run (default 1M)")
    p.add_argument("--rounds", type=int, default=3, help="rounds of every arm (default 3)")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs at a time by hand (default: CPUs)")
    p.add_argument("--json", help="also write the rounds here")
    p.add_argument("--python-by-hand", action="store_true",
                   help="another arm: the same runs by hand as `python -m tjunction` processes (the sweep's code, no Ray)")
    p.add_argument("--worker-niceness", help="another arm: the sweep with RAY_worker_niceness set to this")
    a = p.parse_args()
    if not Path(a.binary).exists():
        p.error(f"{a.binary}: no such binary (cargo build --release -p tjunction-policies)")

    seeds = list(range(1, a.runs + 1))
    rounds = []
    with tempfile.TemporaryDirectory(prefix="tjunction-overhead-") as tmp:
        deps = Path(tmp) / "deps"
        deps.mkdir()
        tjunction._core.export_checkpoint("vae", str(deps))
        for r in range(a.rounds):
            order = ["hand", "sweep"] + (["sweep_niced"] if a.worker_niceness is not None else [])
            order += ["hand_python"] if a.python_by_hand else []
            if r % 2:
                order.reverse()
            got = {}
            for arm in order:
                root = Path(tmp) / f"r{r}-{arm}"
                if arm == "hand":
                    got[arm] = by_hand([a.binary], deps, root, seeds, a.samples, a.jobs)
                elif arm == "hand_python":
                    got[arm] = by_hand([sys.executable, "-m", "tjunction"], deps, root, seeds, a.samples, a.jobs)
                else:
                    got[arm] = by_sweep(root, seeds, a.samples, a.worker_niceness if arm == "sweep_niced" else None)
                print(f"round {r + 1} {arm}: {got[arm]:.1f} s ({a.runs} runs of {a.samples} samples)", flush=True)
                shutil.rmtree(root, ignore_errors=True)
            got["ratio"] = got["sweep"] / got["hand"]
            print(f"round {r + 1} sweep / hand: {got['ratio']:.3f}", flush=True)
            if "sweep_niced" in got:
                got["ratio_niced"] = got["sweep_niced"] / got["hand"]
                print(f"round {r + 1} sweep_niced / hand: {got['ratio_niced']:.3f}", flush=True)
            if "hand_python" in got:
                got["ratio_python"] = got["sweep"] / got["hand_python"]
                print(f"round {r + 1} sweep / hand_python: {got['ratio_python']:.3f}", flush=True)
            rounds.append(got)
    names = {"ratio_niced": "sweep_niced_over_hand", "ratio_python": "sweep_over_hand_python", "ratio": "sweep_over_hand"}
    for key, name in names.items():
        ratios = [g[key] for g in rounds if key in g]
        if ratios:
            print(f"{name}_median: {statistics.median(ratios):.3f} (range {min(ratios):.3f}-{max(ratios):.3f})")
    if a.json:
        Path(a.json).write_text(json.dumps({"runs": a.runs, "samples": a.samples, "rounds": rounds}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

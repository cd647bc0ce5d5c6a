"""Sweeps on a real local Ray cluster: a tiny sweep (2 seeds x 2 tiny
train-ego runs and a tiny cross-evaluation) submitted through --address, and
a second sweep whose worker is killed mid-run and which still finishes with
every run present, the killed run's weights the bytes of the same run never
stopped."""

import glob
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

RAY = str(Path(sys.executable).with_name("ray"))
# Ray >= 2.59 turns token authentication on for local clusters; this
# loopback-only test cluster runs without it, said explicitly.
ENV = {**os.environ, "RAY_AUTH_MODE": "disabled", "RAY_USAGE_STATS_ENABLED": "0"}

TINY = ["--envs", "8", "--steps", "16", "--eval-episodes", "10", "--checkpoint-every", "1"]


def spec(out: Path, samples: int, cross_eval: bool) -> dict:
    s = {
        "out": str(out),
        "seeds": [0, 1],
        "cpus_per_run": 1,
        "train": [
            {"name": "ego_liu2022", "command": "train-ego", "args": ["--vae", "vae", "--samples", str(samples), *TINY]},
            {
                "name": "ego_ours",
                "command": "train-ego",
                "args": ["--vae", "vae_mixed", "--social", "meta", "--samples", str(samples), *TINY],
            },
        ],
    }
    if cross_eval:
        s["cross_eval"] = {"egos": ["liu2022", "ours"], "socials": ["idm", "meta"], "episodes": 10}
    return s


@pytest.fixture(scope="module")
def cluster():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # A short temp dir: Ray's Unix sockets live under it.
    tmp = tempfile.mkdtemp(prefix="tjray")
    subprocess.run(
        [RAY, "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}", "--num-cpus=2",
         "--include-dashboard=false", "--disable-usage-stats", "--object-store-memory=100000000", f"--temp-dir={tmp}"],
        env=ENV, check=True, capture_output=True,
    )
    try:
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([RAY, "stop", "--force"], env=ENV, capture_output=True)
        shutil.rmtree(tmp, ignore_errors=True)


def run_sweep(spec_path: Path, address: str, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "tjunction.sweep", str(spec_path), "--address", address],
        env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kw,
    )


def check_runs(out: Path, samples: int):
    for name in ("ego_liu2022", "ego_ours"):
        for seed in (0, 1):
            found = glob.glob(str(out / "runs" / f"{name}-*" / f"seed{seed}" / f"{name}.json"))
            assert len(found) == 1, f"{name} seed {seed}: {found}"
            m = json.loads(Path(found[0]).read_text())
            assert m["seed"] == seed and m["samples"] >= samples, (name, seed, m["seed"], m["samples"])
            assert Path(found[0]).with_suffix(".safetensors").is_file()
            assert f"--seed {seed}" in m["command"] and m["command"].startswith("tjunction-policies train-ego")


def test_tiny_sweep_on_a_ray_cluster(cluster, tmp_path):
    out = tmp_path / "sweep"
    p = tmp_path / "spec.json"
    p.write_text(json.dumps(spec(out, 2048, cross_eval=True)))
    proc = run_sweep(p, cluster)
    log, _ = proc.communicate(timeout=600)
    assert proc.returncode == 0, log
    check_runs(out, 2048)
    rows = (out / "cross_eval_seeds.csv").read_text().splitlines()
    assert rows[0] == "ego,social,seed,success,collision,timeout,ood"
    cells = {tuple(r.split(",")[:3]) for r in rows[1:]}
    assert cells == {(e, s, str(seed)) for e in ("liu2022", "ours") for s in ("idm", "meta") for seed in (0, 1)}
    summary = (out / "cross_eval_seeds_summary.csv").read_text().splitlines()
    assert len(summary) == 5 and all(r.split(",")[2] == "2" for r in summary[1:])
    assert (out / "cross_eval_seeds.png").stat().st_size > 10_000
    report = json.loads((out / "sweep_report.json").read_text())
    assert report["failed"] == [] and len(report["runs"]) == 6
    # A rerun skips every finished run.
    proc = run_sweep(p, cluster)
    log, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, log
    assert log.count("finished before, skipped") == 4, log


def _task_pids(name: str) -> list[int]:
    pids = []
    for cmd in glob.glob("/proc/[0-9]*/cmdline"):
        try:
            if f"ray::{name}".encode() in Path(cmd).read_bytes():
                pids.append(int(cmd.split("/")[2]))
        except OSError:
            pass
    return pids


def test_a_killed_worker_is_retried_and_resumes(cluster, tmp_path):
    samples = 30_000
    out = tmp_path / "sweep"
    p = tmp_path / "spec.json"
    p.write_text(json.dumps(spec(out, samples, cross_eval=False)))
    proc = run_sweep(p, cluster)
    # Wait until a run has checkpointed part of its way, then kill its worker.
    victim, deadline = None, time.time() + 300
    while victim is None and time.time() < deadline and proc.poll() is None:
        for resume in glob.glob(str(out / "runs" / "*" / "seed*" / "*.resume.json")):
            if json.loads(Path(resume).read_text()).get("samples", 0) > samples // 10:
                pids = _task_pids("train_task")
                if pids:
                    victim = pids[0]
                    os.kill(victim, signal.SIGKILL)
                    break
        time.sleep(0.2)
    assert victim is not None, "no run to kill: the runs finished too fast or never started"
    log, _ = proc.communicate(timeout=900)
    assert proc.returncode == 0, log
    check_runs(out, samples)
    report = json.loads((out / "sweep_report.json").read_text())
    assert report["failed"] == [], report["failed"]
    # One run was started twice, the second time from its periodic checkpoint.
    resumed = []
    for resume in glob.glob(str(out / "runs" / "*" / "seed*" / "*.resume.json")):
        history = json.loads(Path(resume).read_text())["history"]
        if len(history) > 1:
            resumed.append((Path(resume), history))
    assert len(resumed) == 1 and resumed[0][1][1][0] > 0, resumed
    # And it ended with the weights of the same run never stopped, byte for
    # byte: trained again, uninterrupted, in a directory of its own with the
    # same dependencies.
    state, _ = resumed[0]
    d, name = state.parent, state.name.removesuffix(".resume.json")
    argv = json.loads((d / "sweep_done.json").read_text())["argv"]
    fresh = tmp_path / "uninterrupted"
    fresh.mkdir()
    for f in d.glob("*"):
        if f.is_file() and not f.name.startswith(f"{name}.") and f.suffix in (".safetensors", ".json"):
            shutil.copyfile(f, fresh / f.name)
    i = argv.index("--checkpoints")
    argv[i + 1] = str(fresh)
    argv[argv.index("--reports") + 1] = str(fresh / "reports")
    from tjunction.sweep import trainer_env

    subprocess.run([sys.executable, "-m", "tjunction", *argv], env={**ENV, **trainer_env()}, check=True,
                   capture_output=True)
    assert (fresh / f"{name}.safetensors").read_bytes() == (d / f"{name}.safetensors").read_bytes(), \
        f"the resumed run {d} ended with other weights than the same run never stopped"

"""Multi-seed training and evaluation sweeps on Ray.

A sweep is a list of training runs (a ``tjunction-policies`` training
subcommand with its flags) times seeds, plus optionally the cross-evaluation
of the trained egos for every seed and the merged table over seeds. Each run
is one Ray task (``@ray.remote(num_cpus=...)``) that runs the subcommand
in-process (:func:`tjunction.run`: same flags, checkpoints and manifests as
the binary) and writes its checkpoint and manifest into a run directory
named by its flags and seed::

    OUT/runs/<name>-<hash of command and flags>/seed<S>/<name>.{json,safetensors}
    OUT/cross_eval/seed<S>/reports/cross_eval.csv
    OUT/cross_eval_seeds.csv, cross_eval_seeds_summary.csv, cross_eval_seeds.png

A finished run is skipped on a rerun (the pipeline's rule: its manifest
reached its ``--samples`` budget). A task whose worker dies (a killed
process, a lost node) is retried by Ray; the trainer resumes from its last
periodic checkpoint in the run directory. A run that fails is reported with
its error, and no finished run is lost. On a cluster, ``out`` must be a
directory every node sees (NFS-style shared storage).

The spec is TOML (Python ≥ 3.11) or JSON::

    out = "sweeps/egos"            # results (a shared directory on a cluster)
    seeds = [0, 1, 2]
    cpus_per_run = 1                # Ray CPUs per task = trainer threads

    [[train]]
    name = "ego_ours"
    command = "train-ego"
    args = ["--vae", "vae_mixed", "--social", "meta", "--samples", "12000000"]

    [cross_eval]                    # optional
    egos = ["ours", "liu2022"]      # short names (ours, ours_wo_guides, liu2022, ma2020)
    socials = ["idm", "meta"]       # default: all six sets
    episodes = 500

Relative paths (``out``, ``checkpoints``) are relative to the current
directory; keys starting with ``_`` are comments. Dependencies of a run (the VAE, the social drivers, the egos not trained in
the sweep) come from ``checkpoints`` (a directory), or by default from the
checkpoints shipped in the wheel.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from . import _core

#: Short ego names of the cross-evaluation and their checkpoints.
EGO_CHECKPOINTS = {
    "ma2020": "ego_ma2020",
    "liu2022": "ego_liu2022",
    "ours_wo_guides": "ego_ours_wo_guides",
    "ours": "ego_ours",
    "ours_u-3_3": "ego_ours_u-3_3",
}


@dataclass(frozen=True)
class TrainRun:
    """One training run: ``tjunction-policies COMMAND ARGS --name NAME --seed SEED``."""

    name: str
    command: str
    args: tuple[str, ...]
    seed: int

    @property
    def flags_id(self) -> str:
        h = hashlib.sha256(json.dumps([self.command, list(self.args)]).encode()).hexdigest()[:10]
        return f"{self.name}-{h}"

    @property
    def label(self) -> str:
        return f"{self.flags_id}/seed{self.seed}"

    def dir(self, out: Path) -> Path:
        return out / "runs" / self.flags_id / f"seed{self.seed}"

    @property
    def budget(self) -> int | None:
        """The ``--samples`` budget, if the flags give one."""
        a = list(self.args)
        for i, x in enumerate(a):
            if x == "--samples" and i + 1 < len(a):
                return int(a[i + 1])
            if x.startswith("--samples="):
                return int(x.split("=", 1)[1])
        return None


@dataclass
class Spec:
    """A parsed sweep spec (see the module docs)."""

    out: Path
    seeds: list[int]
    train: list[TrainRun]
    cpus_per_run: int = 1
    checkpoints: Path | None = None
    cross_eval: dict | None = None
    source: dict = field(default_factory=dict)

    @staticmethod
    def load(path: str | os.PathLike) -> "Spec":
        p = Path(path)
        text = p.read_text()
        if p.suffix == ".toml":
            try:
                import tomllib
            except ImportError as e:  # Python 3.10
                raise ValueError(f"{p}: TOML specs need Python 3.11 (tomllib); write the spec as JSON") from e
            raw = tomllib.loads(text)
        else:
            raw = json.loads(text)
        return Spec.from_dict(raw)

    @staticmethod
    def from_dict(raw: dict, base: Path = Path(".")) -> "Spec":
        known = {"out", "seeds", "train", "cpus_per_run", "checkpoints", "cross_eval"}
        unknown = {k for k in raw if not k.startswith("_")} - known  # "_comment" keys are notes
        if unknown:
            raise ValueError(f"unknown sweep spec keys {sorted(unknown)} (known: {sorted(known)})")
        if "out" not in raw or "seeds" not in raw:
            raise ValueError("a sweep spec needs `out` (the results directory) and `seeds`")
        seeds = [int(s) for s in raw["seeds"]]
        if not seeds or len(set(seeds)) != len(seeds):
            raise ValueError(f"`seeds` must be distinct and non-empty, got {seeds}")
        runs = []
        for t in raw.get("train", []):
            missing = {"name", "command"} - set(t)
            if missing:
                raise ValueError(f"a [[train]] entry needs {sorted(missing)}: {t}")
            if not str(t["command"]).startswith("train-"):
                raise ValueError(f"[[train]] `{t['name']}`: `{t['command']}` is not a training subcommand")
            args = tuple(str(a) for a in t.get("args", []))
            for reserved in ("--name", "--seed", "--checkpoints", "--reports"):
                if any(a == reserved or a.startswith(reserved + "=") for a in args):
                    raise ValueError(f"[[train]] `{t['name']}`: the sweep sets {reserved} itself")
            runs.extend(TrainRun(str(t["name"]), str(t["command"]), args, s) for s in seeds)
        ce = raw.get("cross_eval")
        if ce is not None:
            bad = set(ce.get("egos", [])) - set(EGO_CHECKPOINTS)
            if bad:
                raise ValueError(f"cross_eval.egos: unknown egos {sorted(bad)} (known: {sorted(EGO_CHECKPOINTS)})")
        if not runs and ce is None:
            raise ValueError("the sweep has neither [[train]] runs nor a [cross_eval]")
        out = Path(raw["out"])
        ck = raw.get("checkpoints")
        return Spec(
            out=out if out.is_absolute() else (base / out),
            seeds=seeds,
            train=runs,
            cpus_per_run=int(raw.get("cpus_per_run", 1)),
            checkpoints=(Path(ck) if Path(ck).is_absolute() else base / ck) if ck else None,
            cross_eval=ce,
            source=raw,
        )


# -- what a task does (runs on a Ray worker) ----------------------------------


def _provide_dependencies(dest: Path, source: Path | None, skip: set[str]) -> None:
    """Copies the dependency checkpoints into ``dest`` (those absent, and
    none named in ``skip``): from ``source``, or the wheel's shipped ones."""
    dest.mkdir(parents=True, exist_ok=True)
    names = _core.shipped_checkpoints() if source is None else sorted(
        p.stem for p in source.glob("*.json") if ".resume" not in p.name
    )
    for name in names:
        if name in skip or (dest / f"{name}.json").exists():
            continue
        if source is None:
            _core.export_checkpoint(name, str(dest))
        else:
            for ext in (".safetensors", ".json"):  # the manifest last: it marks the copy complete
                tmp = dest / f".{name}{ext}.tmp"
                shutil.copyfile(source / f"{name}{ext}", tmp)
                os.replace(tmp, dest / f"{name}{ext}")


def run_finished(run: TrainRun, out: Path) -> bool:
    """Whether ``run``'s manifest reached its budget (or, without a
    ``--samples`` flag, whether it completed once)."""
    d = run.dir(out)
    m = d / f"{run.name}.json"
    if not m.exists() or not (d / f"{run.name}.safetensors").exists():
        return False
    if run.budget is None:
        return (d / "sweep_done.json").exists()
    try:
        return int(json.loads(m.read_text()).get("samples", 0)) >= run.budget
    except (ValueError, OSError):
        return False


def train_task(run: TrainRun, out: str, source: str | None, threads: int) -> dict:
    """Trains ``run`` in its run directory (resuming where a killed attempt
    left off) and returns its record."""
    out_p = Path(out)
    d = run.dir(out_p)
    if run_finished(run, out_p):
        return {"run": run.label, "status": "skipped (finished)", "dir": str(d)}
    t0 = time.time()
    _provide_dependencies(d, Path(source) if source else None, {run.name})
    argv = [run.command, *run.args, "--name", run.name, "--seed", str(run.seed)]
    argv += ["--checkpoints", str(d), "--reports", str(d / "reports")]
    if run.command == "train-ego":
        if "--update-threads" not in run.args:
            argv += ["--update-threads", str(threads)]
        if "--rollout-threads" not in run.args:
            argv += ["--rollout-threads", str(threads)]
        if "--quiet" not in run.args:
            argv.append("--quiet")
    _run(argv)
    rec = {"run": run.label, "status": "trained", "dir": str(d), "argv": argv, "wall_s": time.time() - t0}
    _write_atomic(d / "sweep_done.json", json.dumps(rec, indent=2))
    return rec


def cross_eval_task(seed: int, out: str, source: str | None, runs: list[TrainRun], ce: dict, threads: int) -> dict:
    """The cross-evaluation of seed ``seed``: the egos trained for it (the
    others shipped) against the social sets."""
    out_p = Path(out)
    d = out_p / "cross_eval" / f"seed{seed}"
    table = d / "reports" / "cross_eval.csv"
    key = json.dumps({"ce": ce, "runs": [r.label for r in runs]}, sort_keys=True)
    marker = d / "sweep_done.json"
    if table.exists() and marker.exists() and json.loads(marker.read_text()).get("key") == key:
        return {"run": f"cross_eval/seed{seed}", "status": "skipped (finished)", "table": str(table)}
    t0 = time.time()
    trained = {r.name for r in runs}
    d.mkdir(parents=True, exist_ok=True)
    for r in runs:  # this seed's trained checkpoints
        for ext in (".safetensors", ".json"):
            tmp = d / f".{r.name}{ext}.tmp"
            shutil.copyfile(r.dir(out_p) / f"{r.name}{ext}", tmp)
            os.replace(tmp, d / f"{r.name}{ext}")
    _provide_dependencies(d, Path(source) if source else None, trained)
    argv = ["cross-eval", "--checkpoints", str(d), "--reports", str(d / "reports"), "--jobs", str(threads)]
    if ce.get("egos"):
        argv += ["--egos", ",".join(ce["egos"])]
    if ce.get("socials"):
        argv += ["--socials", ",".join(ce["socials"])]
    if ce.get("episodes"):
        argv += ["--episodes", str(int(ce["episodes"]))]
    _run(argv)
    _write_atomic(marker, json.dumps({"key": key, "argv": argv, "wall_s": time.time() - t0}, indent=2))
    return {"run": f"cross_eval/seed{seed}", "status": "evaluated", "table": str(table), "wall_s": time.time() - t0}


def trainer_env() -> dict[str, str]:
    """The trainer's own process settings (one intra-op thread, the
    allocator's thresholds), which an in-process run cannot set for itself:
    a process that runs one must start with them in its environment."""
    return {"RAYON_NUM_THREADS": "1", "GLIBC_TUNABLES": _core.MALLOC_TUNABLES}


def _write_atomic(path: Path, text: str) -> None:
    """Writes ``text`` to ``path`` through a temporary file renamed over it,
    so a killed worker leaves the old file or the new one whole."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _run(argv: list[str]) -> None:
    from . import run

    run(argv)


# -- the driver ----------------------------------------------------------------


def _fmt_s(s: float) -> str:
    return f"{s / 60:.1f} min" if s >= 120 else f"{s:.0f} s"


def sweep(spec: Spec, address: str | None = None, reports: str | None = None, max_retries: int = 3, log=print) -> dict:
    """Runs ``spec`` on the Ray cluster at ``address`` (or a local one with
    this machine's CPUs) and returns the report (also ``OUT/sweep_report.json``)."""
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=os.cpu_count() or 1, include_dashboard=False, log_to_driver=False)
    spec.out.mkdir(parents=True, exist_ok=True)
    out, src = str(spec.out.resolve()), (str(spec.checkpoints.resolve()) if spec.checkpoints else None)
    opts = dict(
        num_cpus=spec.cpus_per_run,
        max_retries=max_retries,
        retry_exceptions=False,
        runtime_env={"env_vars": trainer_env()},
    )
    train_remote = ray.remote(**opts)(train_task)
    eval_remote = ray.remote(**opts)(cross_eval_task)
    t0 = time.time()
    pending = {}
    for r in spec.train:
        if run_finished(r, spec.out):
            log(f"[sweep] {r.label}: finished before, skipped")
            continue
        pending[train_remote.remote(r, out, src, spec.cpus_per_run)] = ("train", r)
    records, failed = [], []
    evals_submitted: set[int] = set()
    failed_seeds: set[int] = set()
    total = len(pending) + (len(spec.seeds) if spec.cross_eval is not None else 0)
    durations = []

    def maybe_submit_evals():
        if spec.cross_eval is None:
            return
        busy = {r.seed for kind, r in pending.values() if kind == "train"}
        for s in spec.seeds:
            if s in evals_submitted or s in busy or s in failed_seeds:
                continue
            evals_submitted.add(s)
            runs = [r for r in spec.train if r.seed == s]
            pending[eval_remote.remote(s, out, src, runs, spec.cross_eval, spec.cpus_per_run)] = ("cross_eval", s)

    maybe_submit_evals()
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1, timeout=10.0)
        for ref in ready:
            kind, what = pending.pop(ref)
            label = what.label if kind == "train" else f"cross_eval/seed{what}"
            try:
                rec = ray.get(ref)
                records.append(rec)
                durations.append(rec.get("wall_s", 0.0))
            except Exception as e:  # noqa: BLE001 - every failure is reported, none stops the sweep
                msg = _error_message(e)
                failed.append({"run": label, "error": msg})
                log(f"[sweep] FAILED {label}: {msg}")
                if kind == "train":
                    failed_seeds.add(what.seed)
        maybe_submit_evals()
        done = len(records) + len(failed)
        running = len(pending)
        left = ""
        if durations and running:
            mean = sum(durations) / len(durations)
            left = f", about {_fmt_s(mean * running / max(1, min(running, _cpus(ray) // spec.cpus_per_run)))} left"
        log(f"[sweep] {done}/{total} done, {running} running, {len(failed)} failed ({_fmt_s(time.time() - t0)}{left})")
    tables = sorted(
        (s, spec.out / "cross_eval" / f"seed{s}" / "reports" / "cross_eval.csv")
        for s in spec.seeds
        if (spec.out / "cross_eval" / f"seed{s}" / "reports" / "cross_eval.csv").exists()
    )
    merged = None
    if spec.cross_eval is not None and tables:
        argv = ["cross-eval-seeds", "--reports", str(spec.out)]
        for s, p in tables:
            argv += ["--table", f"{s}={p}"]
        _run(argv)
        merged = str(spec.out / "cross_eval_seeds.csv")
        if reports:
            Path(reports).mkdir(parents=True, exist_ok=True)
            for f in ("cross_eval_seeds.csv", "cross_eval_seeds_summary.csv", "cross_eval_seeds.png"):
                shutil.copyfile(spec.out / f, Path(reports) / f)
    report = {
        "spec": spec.source,
        "wall_s": time.time() - t0,
        "runs": records,
        "failed": failed,
        "merged_table": merged,
    }
    tmp = spec.out / ".sweep_report.json.tmp"
    tmp.write_text(json.dumps(report, indent=2, default=str))
    os.replace(tmp, spec.out / "sweep_report.json")
    if started_here:
        ray.shutdown()
    return report


def _cpus(ray) -> int:
    try:
        return int(ray.cluster_resources().get("CPU", 1))
    except Exception:  # noqa: BLE001
        return 1


def _error_message(e: Exception) -> str:
    cause = getattr(e, "cause", None)
    if cause is not None:
        return f"{type(cause).__name__}: {cause}"
    return "".join(traceback.format_exception_only(type(e), e)).strip()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m tjunction.sweep", description="Run a multi-seed training and evaluation sweep on Ray."
    )
    p.add_argument("spec", help="the sweep spec (TOML or JSON; see the module docs)")
    p.add_argument("--address", help="a running Ray cluster (ray://... or HOST:PORT); default: a local one")
    p.add_argument("--reports", help="also copy the merged tables and plot here (e.g. policies/reports)")
    p.add_argument("--max-retries", type=int, default=3, help="retries of a task whose worker died (default 3)")
    a = p.parse_args(argv)
    spec = Spec.load(a.spec)
    report = sweep(spec, address=a.address, reports=a.reports, max_retries=a.max_retries)
    print(f"[sweep] {len(report['runs'])} runs done, {len(report['failed'])} failed, in {_fmt_s(report['wall_s'])}")
    for f in report["failed"]:
        print(f"[sweep]   failed: {f['run']}: {f['error']}")
    if report["merged_table"]:
        print(f"[sweep] merged table: {report['merged_table']}")
    return 1 if report["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())

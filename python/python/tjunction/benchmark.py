"""Bring your own ego: the paper's evaluation as a benchmark any driver can
enter.

``benchmark(driver)`` puts a driver through the protocol that produced the
paper's table: the evaluation episodes no training uses (500 per set by
default), the six social sets with their out-of-distribution marks, 95%
Wilson intervals and the mean time to goal, beside the shipped egos' rows
and the ceilings (read from the shipped reports, not recomputed). The
episodes are the evaluator's own (``tjunction-policies eval`` and
``cross-eval`` run the same code), so a driver that acts as a shipped ego
gets that ego's cells of ``cross_eval.csv`` to the last digit.

A driver is a shipped checkpoint's name, a :class:`tjunction.Policy`, a
Stable-Baselines3 model (anything with ``predict(obs, deterministic=True)``;
SB3 is not imported), or any callable on a batched observation dict (as
:class:`tjunction.TJunctionVectorEnv` returns: ``self``, ``nodes``,
``mask``, and ``latents`` when asked for) returning one action 0, 1 or 2
per row. A callable with a ``reset(first)`` method has it called before
each step with a bool array marking the rows where an episode starts, for
its recurrent state.
"""

from __future__ import annotations

import csv
import io
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from . import _core
from ._spaces import ego_views
from .policy import Policy

PAPER_SETS = ("idm", "meta", "meta_wo_guides", "a2c_u-1_3", "meta_u-3_3", "a2c_u-3_3")
"""The social sets of the paper's cross-evaluation, in its order."""

COLUMNS = ("ego", "social", "success", "collision", "timeout", "ood")
"""The columns of ``cross_eval.csv``."""

DIAL_COLUMNS = ("policy", "ego", "beta", "success", "collision", "timeout")
"""The columns of ``dial.csv``."""

DIAL_BETAS = (-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0)
"""The β the dial turns through by default (``tjunction-policies dial``'s)."""


def _reference(name: str, reports: str | None) -> str:
    if reports is None:
        return _core.shipped_report(name)
    with open(f"{reports}/{name}") as f:
        return f.read()


def _forbidden_seeds() -> dict[int, str]:
    """Seeds an evaluation must not use, with what used them."""
    out = {int(s): "a validation base (model selection ran on its episodes)" for s in _core.LAYOUT["VALIDATION_SEED_BASES"]}
    import json

    for name in _core.shipped_checkpoints():
        seed = json.loads(_core.manifest(name)).get("seed")
        if isinstance(seed, int):
            out.setdefault(seed, f"the training seed of the shipped `{name}`")
    return out


@dataclass
class _Driver:
    name: str
    act: Callable[[dict, np.ndarray], Any]
    latents: str | None
    trained_on: list[str]


def _resolve(driver, name, trained_on, latents, checkpoints) -> _Driver:
    if isinstance(driver, str):
        driver = Policy(driver, checkpoints)
    if isinstance(driver, Policy):
        pol = driver
        sets = trained_on
        if sets is None:
            m = pol.manifest
            sets = _core.trained_sets(__import__("json").dumps(m)) if m else ["idm"]
        return _Driver(
            name or pol.name.removeprefix("ego_"),
            lambda obs, first: pol.act(obs, first=first),
            latents or (pol.name if pol.needs_latents else None),
            list(sets),
        )
    if hasattr(driver, "predict"):
        model = driver

        def sb3(obs, first):
            actions, _ = model.predict(obs, deterministic=True)
            return actions

        return _Driver(name or type(model).__name__, sb3, latents, list(trained_on or []))
    if callable(driver):
        reset = getattr(driver, "reset", None)

        def call(obs, first):
            if callable(reset):
                reset(first)
            return driver(obs)

        return _Driver(name or getattr(driver, "__name__", type(driver).__name__), call, latents, list(trained_on or []))
    raise TypeError(
        f"a driver is a checkpoint name, a tjunction.Policy, a model with predict() or a callable, got {type(driver).__name__}"
    )


def _actions(out, n: int) -> np.ndarray:
    a = np.asarray(out)
    if a.shape != (n,):
        a = a.reshape(-1) if a.size == n and a.ndim == 2 and 1 in a.shape else a
    if a.shape != (n,):
        raise ValueError(f"the driver returned actions of shape {np.asarray(out).shape}; expected ({n},): one action per row")
    if not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"the driver returned actions of dtype {a.dtype}; expected integers 0, 1 or 2")
    return a.astype(np.int64, copy=False)


def _rate_cols(prefix: str, r: dict) -> dict:
    return {prefix: r["p"], f"{prefix}_lo": r["lo"], f"{prefix}_hi": r["hi"]}


@dataclass
class BenchmarkResult:
    """A driver's benchmark: ``rows`` (one dict per set, the columns of
    ``cross_eval.csv`` plus ``success_lo``/``_hi`` and the other intervals,
    ``mean_time_to_goal_s``, ``episodes``, ``wall_s``), and beside it the
    shipped egos' rows and the ceilings (``reference``, ``ceilings``)."""

    rows: list[dict]
    reference: list[dict] = field(default_factory=list)
    ceilings: dict[str, dict[str, float]] = field(default_factory=dict)
    seed: int = 0
    episodes: int = 0
    #: The dial: one dict per β (``ego``, ``policy``, ``beta``, the rates
    #: with their intervals, ``episodes``), every car at that β.
    dial: list[dict] = field(default_factory=list)
    #: The shipped egos' dial rows (``dial.csv``) of the same driver.
    dial_reference: list[dict] = field(default_factory=list)

    def dial_to_csv(self, path: str | None = None) -> str:
        """The dial's rows in the schema of ``dial.csv``; written to ``path``
        if given."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(DIAL_COLUMNS)
        for r in self.dial:
            w.writerow([r["policy"], r["ego"], f"{r['beta']:g}", f"{r['success']:.3f}", f"{r['collision']:.3f}", f"{r['timeout']:.3f}"])
        text = buf.getvalue()
        if path is not None:
            with open(path, "w") as f:
                f.write(text)
        return text

    def to_csv(self, path: str | None = None) -> str:
        """The rows in the schema of ``cross_eval.csv`` (rates with three
        decimals); written to ``path`` if given."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(COLUMNS)
        for r in self.rows:
            w.writerow([r["ego"], r["social"], f"{r['success']:.3f}", f"{r['collision']:.3f}", f"{r['timeout']:.3f}", int(r["ood"])])
        text = buf.getvalue()
        if path is not None:
            with open(path, "w") as f:
                f.write(text)
        return text

    def to_markdown(self) -> str:
        """A table of success / collision / timeout per set (OOD marked *):
        this driver, the shipped egos, the clairvoyant ceiling's and the
        causal planner's success."""
        sets = [r["social"] for r in self.rows]
        lines = ["| ego \\ social | " + " | ".join(sets) + " |", "|---|" + "---|" * len(sets)]

        def cell(r):
            return f"{r['success']:.3f} / {r['collision']:.3f} / {r['timeout']:.3f}" + (" *" if r["ood"] else "")

        egos = [self.rows[0]["ego"]] + sorted({r["ego"] for r in self.reference} - {self.rows[0]["ego"]})
        for ego in egos:
            src = self.rows if ego == self.rows[0]["ego"] else self.reference
            by_set = {r["social"]: r for r in src if r["ego"] == ego}
            lines.append(f"| {ego} | " + " | ".join(cell(by_set[s]) if s in by_set else "" for s in sets) + " |")
        for kind in ("clairvoyant", "causal"):
            c = self.ceilings.get(kind, {})
            if c:
                lines.append(f"| {kind} (success) | " + " | ".join(f"{c[s]:.3f}" if s in c else "" for s in sets) + " |")
        if self.dial:
            policy = self.dial[0]["policy"]
            betas = [r["beta"] for r in self.dial]
            lines += ["", f"The dial: success / collision / timeout with every car driven by `{policy}` at one β.", ""]
            lines += ["| ego \\ β | " + " | ".join(f"{b:g}" for b in betas) + " |", "|---|" + "---|" * len(betas)]
            rows = {self.dial[0]["ego"]: {r["beta"]: r for r in self.dial}}
            for r in self.dial_reference:
                if r["policy"] == policy:
                    rows.setdefault(r["ego"], {})[r["beta"]] = r
            for ego, by_beta in rows.items():
                cells = [f"{by_beta[b]['success']:.3f} / {by_beta[b]['collision']:.3f} / {by_beta[b]['timeout']:.3f}" if b in by_beta else "" for b in betas]
                lines.append(f"| {ego} | " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"

    def plot(self, path: str) -> None:
        """A PNG in the style of ``cross_eval.png``: stacked outcome bars per
        set for this driver and the shipped egos, the ceilings as lines."""
        sets = {r["social"] for r in self.rows}
        rows = [(r["ego"], r["social"], r["success"], r["collision"], r["timeout"], bool(r["ood"])) for r in self.reference if r["social"] in sets]
        rows += [(r["ego"], r["social"], r["success"], r["collision"], r["timeout"], bool(r["ood"])) for r in self.rows]
        ceil = [(s, v) for s, v in self.ceilings.get("clairvoyant", {}).items() if s in sets]
        causal = [(s, v) for s, v in self.ceilings.get("causal", {}).items() if s in sets]
        title = f"benchmark: success / collision / timeout, {self.episodes} episodes per set (labels in red: out of distribution)"
        _core.plot_cross_eval(rows, ceil, causal, title, str(path))


def benchmark(
    driver,
    sets="paper",
    episodes: int = 500,
    seed: int | None = None,
    name: str | None = None,
    trained_on: list[str] | None = None,
    latents: str | None = None,
    checkpoints: str | None = None,
    reports: str | None = None,
    progress: bool = True,
    dial: bool | list[float] = True,
    dial_policy: str = "meta",
) -> BenchmarkResult:
    """Runs ``driver`` (see the module's documentation) over ``episodes``
    evaluation episodes of each social set of ``sets`` (``"paper"``: the
    six of the paper) and returns a :class:`BenchmarkResult`.

    ``seed`` is the episodes' base (default: the evaluation base, which no
    training uses); a training seed or a validation base is refused.
    ``trained_on`` names the sets the driver trained among (the others are
    marked out of distribution; a shipped checkpoint's come from its
    manifest). ``latents`` gives the observations the latent traits of
    that checkpoint's trait inference (a :class:`tjunction.Policy` that
    needs them gets its own). ``checkpoints`` is where social drivers and
    the driver's checkpoint are read (default: the shipped ones),
    ``reports`` where the reference rows are (default: the shipped
    reports). A progress line goes to stderr unless ``progress=False``.

    ``dial`` turns the β dial as ``tjunction-policies dial`` does: the
    driver among cars all driven by ``dial_policy`` (``meta``,
    ``meta_wo_guides``, ``a2c``) at one fixed β, ``episodes`` episodes per
    β (``True``: β = −3, −2, …, 3; a list: those; ``False``: no dial)."""
    if seed is None:
        seed = _core.LAYOUT["EVAL_SEED_BASE"]
    seed = int(seed)
    forbidden = _forbidden_seeds()
    if seed in forbidden:
        raise ValueError(
            f"seed {seed} is {forbidden[seed]}: a driver could have been tuned on those episodes; "
            "benchmark on the evaluation base (the default) or another seed no training used"
        )
    if not 0 <= seed < 2**64:
        raise ValueError(f"seed {seed} is not an unsigned 64-bit integer")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    set_list = list(PAPER_SETS) if sets == "paper" else ([sets] if isinstance(sets, str) else list(sets))
    unknown = [s for s in set_list if s not in PAPER_SETS]
    if unknown or not set_list:
        raise ValueError(f"unknown social sets {unknown} (available: {', '.join(PAPER_SETS)})")
    betas = DIAL_BETAS if dial is True else ([] if dial is False else [float(b) for b in dial])
    if any(not -10.0 <= b <= 10.0 for b in betas):
        raise ValueError(f"dial β {betas} out of range: each must be within [-10, 10]")
    d = _resolve(driver, name, trained_on, latents, checkpoints)
    rows = []
    for social in set_list:
        r, wall = _run_cell(d, _core.BenchRun(social, episodes, seed, 0.75, d.latents, checkpoints), f"vs {social}", episodes, progress)
        row = {"ego": d.name, "social": social}
        for k in ("success", "collision", "timeout"):
            row.update(_rate_cols(k, r[k]))
        row.update(ood=social not in d.trained_on, mean_time_to_goal_s=r["mean_time_to_goal_s"], episodes=r["episodes"], wall_s=wall)
        rows.append(row)
    dial_rows = []
    for beta in betas:
        run = _core.BenchRun(dial_policy, episodes, seed, 0.75, d.latents, checkpoints, beta)
        r, wall = _run_cell(d, run, f"dial {dial_policy} at β={beta:g}", episodes, progress)
        row = {"ego": d.name, "policy": dial_policy, "beta": beta}
        for k in ("success", "collision", "timeout"):
            row.update(_rate_cols(k, r[k]))
        row.update(episodes=r["episodes"], wall_s=wall)
        dial_rows.append(row)
    reference = [
        {"ego": r["ego"], "social": r["social"], "success": float(r["success"]), "collision": float(r["collision"]), "timeout": float(r["timeout"]), "ood": r["ood"] == "1"}
        for r in csv.DictReader(io.StringIO(_reference("cross_eval.csv", reports)))
    ]
    ceilings: dict[str, dict[str, float]] = {}
    for r in csv.DictReader(io.StringIO(_reference("oracle.csv", reports))):
        ceilings.setdefault(r["kind"], {})[r["social"]] = float(r["success"])
    dial_reference = [
        {"ego": r["ego"], "policy": r["policy"], "beta": float(r["beta"]), "success": float(r["success"]), "collision": float(r["collision"]), "timeout": float(r["timeout"])}
        for r in csv.DictReader(io.StringIO(_reference("dial.csv", reports)))
    ] if betas else []
    return BenchmarkResult(rows=rows, reference=reference, ceilings=ceilings, seed=seed, episodes=episodes, dial=dial_rows, dial_reference=dial_reference)


def _run_cell(d: _Driver, run, what: str, episodes: int, progress: bool) -> tuple[dict, float]:
    """Drives ``run``'s episodes with ``d``; its result and wall time."""
    t0 = time.perf_counter()
    b = run.buffers()
    n = run.num_worlds
    obs = ego_views(b["obs"], b["latents"] if d.latents else None, n)
    first = b["first"]
    shown = -1
    while not run.done():
        run.observe()
        run.step(_actions(d.act(obs, first.copy()), n))
        if progress:
            k = run.finished()
            if k != shown and (k - shown >= max(1, episodes // 50) or k == episodes):
                shown = k
                print(f"\rbenchmark {d.name} {what}: {k}/{episodes} episodes", end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    return run.result(), time.perf_counter() - t0

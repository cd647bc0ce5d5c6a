#!/usr/bin/env python3
"""Fails when a figure of the README's results table or of the book's result
tables disagrees with the report it comes from.

Checked, each against its source:

- README.md, the table under "## Results": every decimal figure of its
  "figure" column, row by row, against policies/reports/{cross_eval,
  cross_eval_seeds,dial}.csv,
  the trainer benchmark log (docs/record/bench-2026-12-16.log) and the
  simulator's table in docs/src/performance.md;
- docs/src/results/cross_eval.md: every cell of the cross-evaluation table
  (success, collision, its 95% interval, timeout, the out-of-distribution
  mark) against cross_eval.csv and cross_eval.json, the `ours` vs `liu2022`
  collision table and the baseline ego's table against cross_eval.csv, the
  ceiling table against oracle.csv and cross_eval.csv;
- docs/src/results/cross_eval.md, the tables over seeds: every mean ± sd
  and every 95% interval of a seed mean against cross_eval_seeds.csv (the
  statistics recomputed from its per-seed rows) and its summary;
- docs/src/results/dial.md: every cell of the three dial tables and the IDM
  reference above each against dial.csv and dial.json;
- docs/src/results/validation.md: the KL, reward (with interval) and speed of
  every β against kl_vs_beta.csv, reward_vs_beta.csv and speed_vs_beta.csv;
- docs/src/drivers/egos.md: the VAE separation table against vae_separation.csv;
- docs/src/performance.md: the trainer tables (medians, ranges, rollout,
  update, achieved GFLOP/s, sgemm roofline) against the benchmark log.

A figure taken from a report with fixed decimals (the CSVs' rates) must equal
it as written; a figure computed from raw values (intervals, medians, KL) must
be that value rounded half up to the decimals the table uses.

Usage: python3 docs/check_figures.py      (exit 1 and one line per mismatch)
"""

import csv
import json
import re
import statistics
import sys
from decimal import ROUND_HALF_UP, Decimal
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REPORTS = ROOT / "policies" / "reports"
BOOK = ROOT / "docs" / "src"
BENCH_LOG = ROOT / "docs" / "record" / "bench-2026-12-16.log"

NUM = re.compile(r"(?<![\w.])-?\d+\.\d+(?![\w.]*\d)")
SETS = {
    "IDM": "idm",
    "Meta-RL": "meta",
    "Meta-RL-w/o-g": "meta_wo_guides",
    "A2C-U{−1,3}": "a2c_u-1_3",
    "Meta-RL-U(−3,3)": "meta_u-3_3",
    "A2C-U{−3,3}": "a2c_u-3_3",
}

errors: list[str] = []
checked = 0


def rel(p: Path) -> str:
    return str(p.relative_to(ROOT))


def rounded(x, places: int) -> str:
    """`x` (a float or a decimal string) rounded half up to `places` decimals."""
    q = Decimal(1).scaleb(-places)
    return str(Decimal(str(x)).quantize(q, rounding=ROUND_HALF_UP))


def decimals(s: str) -> int:
    return len(s.split(".")[1]) if "." in s else 0


def expect(where: str, what: str, quoted: str, expected: str, source: str) -> None:
    global checked
    checked += 1
    if quoted != expected:
        errors.append(f"{where}: {what}: the page says {quoted}, {source} gives {expected}")


def expect_rounding(where: str, what: str, quoted: str, value: float, source: str) -> None:
    """`quoted` must be `value` rounded half up at the quoted precision."""
    expect(where, what, quoted, rounded(value, decimals(quoted)), source)


def tables(path: Path):
    """(line number of the table's first row, the last non-table line before it,
    rows as lists of stripped cells) of every Markdown table of `path`."""
    lines = path.read_text(encoding="utf-8").splitlines()
    out, cur, start, before, last_text = [], [], 0, "", ""
    for k, line in enumerate(lines, 1):
        if line.lstrip().startswith("|"):
            if not cur:
                start, before = k, last_text
            cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
            if not all(re.fullmatch(r":?-+:?", c) for c in cells):
                cur.append(cells)
        else:
            if cur:
                out.append((start, before, cur))
                cur = []
            if line.strip():
                last_text = line.strip()
    if cur:
        out.append((start, before, cur))
    return out


def find_table(path: Path, header_start: list[str]):
    found = [t for t in tables(path) if t[2][0][: len(header_start)] == header_start]
    if not found:
        errors.append(f"{rel(path)}: no table whose header starts {header_start}")
    return found


def strip_code(s: str) -> str:
    return s.replace("`", "").replace("*", "").strip()


# --- the reports --------------------------------------------------------------------------------

def read_csv(name: str):
    with open(REPORTS / name, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


CROSS = {(r["ego"], r["social"]): r for r in read_csv("cross_eval.csv")}
CROSS_JSON = {(c["ego"], c["social"]): c for c in json.loads((REPORTS / "cross_eval.json").read_text())["cells"]}
DIAL = {(r["policy"], r["ego"], r["beta"]): r for r in read_csv("dial.csv")}
SEEDS: dict = {}
for _r in read_csv("cross_eval_seeds.csv"):
    _c = SEEDS.setdefault((_r["ego"], _r["social"]), {"success": [], "collision": [], "ood": _r["ood"]})
    _c["success"].append(float(_r["success"]))
    _c["collision"].append(float(_r["collision"]))
SEEDS_SUMMARY = {(r["ego"], r["social"]): r for r in read_csv("cross_eval_seeds_summary.csv")}
# Student's t, 97.5% quantile, by degrees of freedom (the seed counts a
# table may have: 2 to 5 seeds).
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776}


def seed_stats(ego: str, social: str, col: str):
    """(mean, sample sd, 95% interval of the mean clipped to [0, 1]) over seeds."""
    v = SEEDS[(ego, social)][col]
    m, sd = statistics.mean(v), statistics.stdev(v)
    h = T975[len(v) - 1] * sd / len(v) ** 0.5
    return m, sd, (max(0.0, m - h), min(1.0, m + h))
ORACLE = {r["social"]: r for r in read_csv("oracle.csv") if r.get("kind", "clairvoyant") == "clairvoyant"}
CAUSAL = {r["social"]: r for r in read_csv("oracle.csv") if r.get("kind") == "causal"}
SHIELD = {(r["ego"], r["social"]): r for r in read_csv("cross_eval_shield.csv")}
DIAL_JSON = json.loads((REPORTS / "dial.json").read_text())
DIAL_IDM = {c["ego"]: c["result"] for c in DIAL_JSON["cells"] if c["policy"] == "idm"}


def bench_log():
    """Per label (`2b6aeb3 as written`, ...): lists of the five rounds' values."""
    text = BENCH_LOG.read_text(encoding="utf-8")
    labels = {"base-as-written": "2b6aeb3 as written", "base-rayon1": "2b6aeb3, `RAYON_NUM_THREADS=1`", "new": "current"}
    out = {}
    for key, label in labels.items():
        ego = re.findall(rf"^ego {key} (.*)$", text, re.M)
        social = re.findall(
            rf"^social {key} guides: .*?\((\d+)/s \| meta: .*?\((\d+)/s \| a2c: .*?\((\d+)/s", text, re.M
        )

        def field(pattern):
            return [float(re.search(pattern, line).group(1)) for line in ego]

        g, m, a = ([float(r[i]) for r in social] for i in range(3))
        out[label] = {
            "end": field(r"train_samples_per_s: (\d+)"),
            "rollout": field(r"rollout_samples_per_s: (\d+)"),
            "update": field(r"update_samples_per_s: (\d+)"),
            "achieved": field(r"achieved: ([\d.]+) GFLOP/s"),
            "sgemm": field(r"sgemm 1024³ ([\d.]+) GFLOP/s"),
            "guides": g,
            "meta": m,
            "a2c": a,
            # The three trainers one after the other: 3 × 60k agent-samples over their summed times.
            "all": [3 / (1 / x + 1 / y + 1 / z) for x, y, z in zip(g, m, a)],
        }
        if len(ego) != 5 or len(social) != 5:
            errors.append(f"{rel(BENCH_LOG)}: expected 5 rounds of `{key}`, found {len(ego)} / {len(social)}")
    return out


BENCH = bench_log()


def k(x: float) -> float:
    return x / 1000


# --- README ---------------------------------------------------------------------------------------

SIM_LOG = ROOT / "docs/record/bench-sim-2026-12-16b.log"


def sim_speed_from_log() -> str:
    """Median `env_steps_per_s` of the simulator benchmark's log, in M steps/s, 2 decimals."""
    runs = [float(m) for m in re.findall(r"env_steps_per_s: (\d+)", SIM_LOG.read_text(encoding="utf-8"))]
    if not runs:
        errors.append(f"{rel(SIM_LOG)}: no `env_steps_per_s` line")
        return "?"
    return rounded(statistics.median(runs) / 1e6, 2)


def sim_speed_in_performance() -> str:
    global checked
    for line_no, _, rows in find_table(BOOK / "performance.md", ["what", "figure"]):
        for r in rows:
            if r[0] == "env steps/s, one core":
                quoted = NUM.findall(r[1])[0]
                want = sim_speed_from_log()
                checked += 1
                if quoted != want:
                    errors.append(
                        f"docs/src/performance.md: `env steps/s, one core` is {quoted} M, the median of {rel(SIM_LOG)} is {want} M"
                    )
                return quoted
    errors.append("docs/src/performance.md: no row `env steps/s, one core` in the simulator's table")
    return "?"


def check_readme() -> None:
    path = ROOT / "README.md"
    text = path.read_text(encoding="utf-8")
    section = text.split("\n## Results", 1)
    if len(section) < 2:
        errors.append("README.md: no `## Results` section")
        return
    body = section[1].split("\n## ", 1)[0]
    tmp = [t for t in tables_from_text(body) if t[0][:2] == ["what", "figure"]]
    if len(tmp) != 1:
        errors.append("README.md: the Results section needs exactly one table with columns `what | figure | ...`")
        return
    c = lambda ego, social, col: CROSS[(ego, social)][col]  # noqa: E731
    d = lambda ego, beta: DIAL[("meta", ego, beta)]["success"]  # noqa: E731
    ood = ["meta_wo_guides", "a2c_u-1_3", "meta_u-3_3", "a2c_u-3_3"]
    rows = {
        "Simulator speed": (lambda: [sim_speed_in_performance()], "docs/src/performance.md"),
        "Trainer speed": (
            lambda: [rounded(k(statistics.median(BENCH["current"]["end"])), 1)]
            + [rounded(vectorise_ratio(kind), 2) for kind in ("ego", "social")],
            rel(BENCH_LOG) + " (median of the `ego new` rounds) and " + rel(VECTORISE_LOG) + " (median per-round ratios)",
        ),
        "Baseline ego": (
            lambda: [c("liu2022", "idm", x) for x in ("success", "collision", "timeout")],
            "cross_eval.csv",
        ),
        "Cross-evaluation: collision": (
            lambda: [v for s in ood for v in (c("ours", s, "collision"), c("liu2022", s, "collision"))],
            "cross_eval.csv",
        ),
        "Cross-evaluation: success": (
            lambda: [c("ours", "idm", "success"), c("liu2022", "idm", "success")],
            "cross_eval.csv",
        ),
        "Beyond the paper, the robust ego trained over the whole dial": (
            lambda: [c(e, s, "success") for s in ("meta_u-3_3", "a2c_u-1_3") for e in ("ours_u-3_3", "ours")],
            "cross_eval.csv",
        ),
        "Over 3 training seeds, success": (
            lambda: [rounded(seed_stats(e, "idm", "success")[i], 3) for e in ("ours", "ours_wo_guides", "liu2022") for i in (0, 1)],
            "cross_eval_seeds.csv",
        ),
        "Over 3 training seeds, collision": (
            lambda: [rounded(seed_stats(e, s, "collision")[0], 3) for s in ood for e in ("ours", "liu2022")],
            "cross_eval_seeds.csv",
        ),
        "The dial: success of `liu2022`": (lambda: [d("liu2022", b) for b in ("-3", "0", "2")], "dial.csv"),
        "The dial: success of `ours`": (lambda: [d("ours", b) for b in ("-3", "0", "2")], "dial.csv"),
        "A causal planner": (
            lambda: [CAUSAL[s][x] for s in ("a2c_u-1_3", "a2c_u-3_3") for x in ("success", "collision")]
            + [rounded(seed_stats("ours", s, x)[0], 3) for s in ("a2c_u-1_3", "a2c_u-3_3") for x in ("success", "collision")],
            "oracle.csv and cross_eval_seeds.csv",
        ),
        "A safety layer on `ours`": (
            lambda: [SHIELD[("ours+shield", s)][x] for s in ("idm", "a2c_u-1_3") for x in ("collision", "timeout")]
            + [c("ours", s, x) for s in ("idm", "a2c_u-1_3") for x in ("collision", "timeout")],
            "cross_eval_shield.csv and cross_eval.csv",
        ),
        "The ceiling": (
            lambda: [ORACLE[s]["success"] for s in ("idm", "meta", "meta_wo_guides", "a2c_u-1_3", "meta_u-3_3", "a2c_u-3_3")],
            "oracle.csv",
        ),
    }
    seen = set()
    for cells in tmp[0][1:]:
        label, figure = cells[0], cells[1]
        key = next((r for r in rows if label.startswith(r)), None)
        if key is None:
            errors.append(f"README.md: results row `{label}` has no check in docs/check_figures.py: add one")
            continue
        seen.add(key)
        quoted = NUM.findall(figure)
        want, source = rows[key][0](), rows[key][1]
        global checked
        checked += len(want)
        if quoted != want:
            errors.append(f"README.md: results row `{label}`: the figures are {quoted}, {source} gives {want}")
    for r in rows:
        if r not in seen:
            errors.append(f"README.md: the results table has no row `{r}...`")


def tables_from_text(text: str):
    rows, out = [], []
    for line in text.splitlines() + [""]:
        if line.lstrip().startswith("|"):
            cells = [x.strip() for x in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
            if not all(re.fullmatch(r":?-+:?", x) for x in cells):
                rows.append(cells)
        elif rows:
            out.append(rows)
            rows = []
    return out


# --- the book's result tables -----------------------------------------------------------------

CELL = re.compile(r"^(\d\.\d{3}) / (\d\.\d{3})(?: \[(\d\.\d{3}), (\d\.\d{3})\])? / (\d\.\d{3})( \*)?$")


def check_cross_eval() -> None:
    path = BOOK / "results" / "cross_eval.md"
    where = rel(path)
    for line, _, rows in find_table(path, ["ego \\ social"]):
        header = rows[0]
        socials = [SETS.get(h) for h in header[1:]]
        if None in socials:
            errors.append(f"{where}:{line}: unknown social set in the header {header[1:]}")
            continue
        for r in rows[1:]:
            ego = strip_code(r[0])
            for social, cell in zip(socials, r[1:]):
                m = CELL.match(cell)
                if not m or m.group(3) is None:
                    errors.append(f"{where}:{line}: `{ego}` × `{social}`: cannot read the cell `{cell}`")
                    continue
                src = CROSS.get((ego, social))
                js = CROSS_JSON.get((ego, social))
                if src is None or js is None:
                    errors.append(f"{where}:{line}: no cell `{ego}` × `{social}` in cross_eval.csv / .json")
                    continue
                w = f"{where}:{line}: `{ego}` × `{social}`"
                expect(w, "success", m.group(1), src["success"], "cross_eval.csv")
                expect(w, "collision", m.group(2), src["collision"], "cross_eval.csv")
                expect(w, "timeout", m.group(5), src["timeout"], "cross_eval.csv")
                expect(w, "collision interval, low", m.group(3), rounded(js["result"]["collision"]["lo"], 3), "cross_eval.json")
                expect(w, "collision interval, high", m.group(4), rounded(js["result"]["collision"]["hi"], 3), "cross_eval.json")
                expect(w, "out-of-distribution mark", "*" if m.group(6) else "none", "*" if src["ood"] == "1" else "none", "cross_eval.csv")
    for line, _, rows in find_table(path, ["set", "`ours`", "`liu2022`"]):
        for r in rows[1:]:
            social = SETS.get(r[0])
            for ego, cell in (("ours", r[1]), ("liu2022", r[2])):
                expect(f"{where}:{line}: `{ego}` × `{social}`", "collision", cell, CROSS[(ego, social)]["collision"], "cross_eval.csv")
    for line, _, rows in find_table(path, ["social set", "success", "collision", "timeout"]):
        for r in rows[1:]:
            social = SETS.get(r[0].split(" (")[0])
            if social is None:
                errors.append(f"{where}:{line}: unknown social set `{r[0]}`")
                continue
            for col, cell in zip(("success", "collision", "timeout"), r[1:]):
                expect(f"{where}:{line}: `liu2022` × `{social}`", col, cell, CROSS[("liu2022", social)][col], "cross_eval.csv")


SEED_CELL = re.compile(r"^(\d\.\d{3}) ± (\d\.\d{3}) / (\d\.\d{3}) ± (\d\.\d{3})( \*)?$")
INTERVAL = re.compile(r"^(\d\.\d{3}) \[(\d\.\d{3}), (\d\.\d{3})\]$")


def expect_interval(where: str, cell: str, ego: str, social: str, col: str) -> None:
    m = INTERVAL.match(cell)
    if not m:
        errors.append(f"{where}: cannot read the interval `{cell}`")
        return
    mean, _, (lo, hi) = seed_stats(ego, social, col)
    for what, q, v in (("mean", m.group(1), mean), ("interval, low", m.group(2), lo), ("interval, high", m.group(3), hi)):
        expect_rounding(f"{where}: `{ego}` × `{social}`", f"{col} {what}", q, v, "cross_eval_seeds.csv")


def check_seeds() -> None:
    path = BOOK / "results" / "cross_eval.md"
    where = rel(path)
    for line, _, rows in find_table(path, ["ego \\ social, over seeds"]):
        socials = [SETS.get(h) for h in rows[0][1:]]
        for r in rows[1:]:
            ego = strip_code(r[0])
            for social, cell in zip(socials, r[1:]):
                w = f"{where}:{line}: `{ego}` × `{social}`"
                m = SEED_CELL.match(cell)
                if not m or (ego, social) not in SEEDS:
                    errors.append(f"{w}: cannot read the cell `{cell}` or no such cell in cross_eval_seeds.csv")
                    continue
                for col, qm, qs in (("success", m.group(1), m.group(2)), ("collision", m.group(3), m.group(4))):
                    mean, sd, _ = seed_stats(ego, social, col)
                    expect_rounding(w, f"{col} mean", qm, mean, "cross_eval_seeds.csv")
                    expect_rounding(w, f"{col} sd", qs, sd, "cross_eval_seeds.csv")
                    summary = SEEDS_SUMMARY[(ego, social)]
                    expect_rounding(w, f"{col} mean", qm, float(summary[f"{col}_mean"]), "cross_eval_seeds_summary.csv")
                ood = "*" if SEEDS[(ego, social)]["ood"] == "1" else "none"
                expect(w, "out-of-distribution mark", "*" if m.group(5) else "none", ood, "cross_eval_seeds.csv")
    for line, _, rows in find_table(path, ["set, collision over seeds", "`ours`", "`liu2022`"]):
        for r in rows[1:]:
            for ego, cell in (("ours", r[1]), ("liu2022", r[2])):
                expect_interval(f"{where}:{line}", cell, ego, SETS[r[0]], "collision")
    for line, _, rows in find_table(path, ["set, over seeds", "`ours` success"]):
        cols = [(strip_code(h).split(" ")[0], h.split(" ")[-1]) for h in rows[0][1:]]
        for r in rows[1:]:
            for (ego, col), cell in zip(cols, r[1:]):
                expect_interval(f"{where}:{line}", cell, ego, SETS[r[0]], col)


def check_ceiling() -> None:
    path = BOOK / "results" / "cross_eval.md"
    where = rel(path)
    for line, _, rows in find_table(path, ["set", "oracle success", "oracle collision", "oracle timeout"]):
        egos = [strip_code(h).replace(" success", "") for h in rows[0][4:]]
        for r in rows[1:]:
            social = SETS.get(r[0])
            if social is None or social not in ORACLE:
                errors.append(f"{where}:{line}: no ceiling for the set `{r[0]}` in oracle.csv")
                continue
            for col, cell in zip(("success", "collision", "timeout"), r[1:4]):
                expect(f"{where}:{line}: oracle × `{social}`", col, cell, ORACLE[social][col], "oracle.csv")
            for ego, cell in zip(egos, r[4:]):
                expect(f"{where}:{line}: `{ego}` × `{social}`", "success", cell, CROSS[(ego, social)]["success"], "cross_eval.csv")


def check_dial() -> None:
    path = BOOK / "results" / "dial.md"
    where = rel(path)
    found = 0
    for line, before, rows in tables(path):
        if rows[0][0] != "driver":
            continue
        m = re.match(r"^ego `(\w+)` \(among IDM cars: (\d\.\d{3}) / (\d\.\d{3}) / (\d\.\d{3})\):$", before)
        if not m:
            errors.append(f"{where}:{line}: the line above a dial table must read `ego `NAME` (among IDM cars: s / c / t):`")
            continue
        found += 1
        ego = m.group(1)
        idm = DIAL_IDM.get(ego)
        if idm is None:
            errors.append(f"{where}:{line}: dial.json has no IDM reference for `{ego}`")
            continue
        for col, q in zip(("success", "collision", "timeout"), m.groups()[1:]):
            expect(f"{where}:{line - 2}: `{ego}` among IDM cars", col, q, rounded(idm[col]["p"], 3), "dial.json")
        betas = [h.replace("β = ", "").replace("−", "-") for h in rows[0][1:]]
        for r in rows[1:]:
            policy = strip_code(r[0])
            for beta, cell in zip(betas, r[1:]):
                src = DIAL.get((policy, ego, beta))
                cm = re.match(r"^(\d\.\d{3}) / (\d\.\d{3}) / (\d\.\d{3})$", cell)
                if src is None or cm is None:
                    errors.append(f"{where}:{line}: `{policy}` × `{ego}` at β = {beta}: no such row in dial.csv or cannot read `{cell}`")
                    continue
                for col, q in zip(("success", "collision", "timeout"), cm.groups()):
                    expect(f"{where}:{line}: `{policy}`, ego `{ego}`, β = {beta}", col, q, src[col], "dial.csv")
    if found != 3:
        errors.append(f"{where}: expected the dial tables of 3 egos, found {found}")


def check_validation() -> None:
    path = BOOK / "results" / "validation.md"
    where = rel(path)
    kl = {rounded(r["beta"], 1): r for r in read_csv("kl_vs_beta.csv")}
    rw = {rounded(r["beta"], 1): r for r in read_csv("reward_vs_beta.csv")}
    sp = {rounded(r["beta"], 1): r for r in read_csv("speed_vs_beta.csv")}
    for line, _, rows in find_table(path, ["β", "KL(guide‖meta)"]):
        if len(rows) != 10:
            errors.append(f"{where}:{line}: expected 9 β rows, found {len(rows) - 1}")
        for r in rows[1:]:
            beta = rounded(r[0].replace("−", "-"), 1)
            w = f"{where}:{line}: β = {r[0]}"
            cells = [strip_code(x) for x in r[1:]]
            if beta not in kl or beta not in rw or beta not in sp:
                errors.append(f"{w}: no such β in the CSVs")
                continue
            expect(w, "KL meta", cells[0], rounded(kl[beta]["kl_meta"], 3), "kl_vs_beta.csv")
            expect(w, "KL w/o guides", cells[1], rounded(kl[beta]["kl_meta_wo_guides"], 3), "kl_vs_beta.csv")
            for i, (col, ci) in enumerate(
                (("reward_meta", "reward_meta_ci95"), ("reward_meta_wo_guides", "reward_meta_wo_guides_ci95")), 2
            ):
                m = re.match(r"^(-?\d+\.\d{2}) ± (\d+\.\d{2})$", cells[i])
                if not m:
                    errors.append(f"{w}: cannot read the reward cell `{cells[i]}`")
                    continue
                expect(w, col, m.group(1), rounded(rw[beta][col], 2), "reward_vs_beta.csv")
                expect(w, ci, m.group(2), rounded(rw[beta][ci], 2), "reward_vs_beta.csv")
            expect(w, "speed meta", cells[4], rounded(sp[beta]["speed_meta"], 2), "speed_vs_beta.csv")
            expect(w, "speed w/o guides", cells[5], rounded(sp[beta]["speed_meta_wo_guides"], 2), "speed_vs_beta.csv")


def check_vae() -> None:
    path = BOOK / "drivers" / "egos.md"
    where = rel(path)
    sep = {(r["features"], r["subset"]): r for r in read_csv("vae_separation.csv")}
    want = {
        "logistic regression (all windows)": [sep[("mu", "all")]["accuracy"]],
        "logistic regression, windows with / without a front car": [
            sep[("mu", "with_front_car")]["accuracy"],
            sep[("mu", "no_front_car")]["accuracy"],
        ],
        "25-nearest neighbours": [sep[("mu_knn25", "all")]["accuracy"]],
        "majority class": [sep[("mu", "all")]["majority"]],
    }
    for line, _, rows in find_table(path, ["classifier on the latent mean μ", "accuracy"]):
        for r in rows[1:]:
            if r[0] not in want:
                errors.append(f"{where}:{line}: row `{r[0]}` has no check in docs/check_figures.py")
                continue
            for q, v in zip(NUM.findall(r[1]), want[r[0]]):
                expect(f"{where}:{line}: {r[0]}", "accuracy", q, rounded(v, 3), "vae_separation.csv")


def bench_rows(path: Path, header: list[str]):
    """The rows of `path`'s benchmark table headed `header`, each with its
    `where` prefix and the log's rounds of that row (unknown rows are errors)."""
    where = rel(path)
    for line, _, rows in find_table(path, header):
        for r in rows[1:]:
            b = BENCH.get(r[0])
            if b is None:
                errors.append(f"{where}:{line}: unknown benchmark row `{r[0]}`")
                continue
            yield f"{where}:{line}: `{r[0]}`", r, b


def check_performance() -> None:
    path = BOOK / "performance.md"
    for w, r, b in bench_rows(path, ["ego trainer (`bench-train`)"]):
        end = NUM.findall(r[1])
        if len(end) != 3:
            errors.append(f"{w}: the end-to-end cell needs median (low–high): `{r[1]}`")
        else:
            for q, v, what in zip(end, (statistics.median(b["end"]), min(b["end"]), max(b["end"])), ("median", "low", "high")):
                expect_rounding(w, f"end to end, {what} (k samples/s)", q, k(v), rel(BENCH_LOG))
        for col, cell in (("rollout", r[2]), ("update", r[3])):
            q = re.match(r"^\*?\*?(\d+(?:\.\d+)?)k", cell).group(1)
            expect_rounding(w, f"{col} (k samples/s)", q, k(statistics.median(b[col])), rel(BENCH_LOG))
        q = re.match(r"^\*?\*?(\d+\.\d+) GFLOP/s", r[4]).group(1)
        expect_rounding(w, "achieved GFLOP/s", q, statistics.median(b["achieved"]), rel(BENCH_LOG))
        sg = re.search(r"its (\d+) GFLOP/s sgemm", r[4])
        if sg:
            expect_rounding(w, "sgemm GFLOP/s", sg.group(1), statistics.median(b["sgemm"]), rel(BENCH_LOG))
    for w, r, b in bench_rows(path, ["social trainers (60k agent-samples each, `ego_liu2022` driving)"]):
        for col, cell in zip(("guides", "meta", "a2c", "all"), r[1:]):
            q = re.match(r"^\*?\*?(\d+\.\d+)k", cell).group(1)
            expect_rounding(w, f"{col} (k agent-samples/s)", q, k(statistics.median(b[col])), rel(BENCH_LOG))


SWEEP_LOG = ROOT / "docs" / "record" / "sweep-overhead-2026-12-21.log"


def sweep_ratios():
    """The per-round ratios of the sweep overhead log: sweep (Ray's default
    worker priority) over the binary by hand, and over `python -m tjunction`
    by hand. Runs 1 and 2 name Ray's default `sweep_nice15` (their `sweep`
    ran its workers at nice 0); run 3's `sweep` is Ray's default."""
    hand, python, run = [], [], 0
    for line in SWEEP_LOG.read_text(encoding="utf-8").splitlines():
        m = re.match(r"# Run (\d+)", line)
        if m:
            run = int(m.group(1))
            continue
        m = re.match(r"round \d+ (\w+) / (\w+): (\d+\.\d+)$", line)
        if not m:
            continue
        arm, base, v = m.group(1), m.group(2), float(m.group(3))
        default = "sweep_nice15" if run in (1, 2) else "sweep"
        if arm == default and base == "hand":
            hand.append(v)
        elif run == 3 and arm == "sweep" and base == "hand_python":
            python.append(v)
    return {"against the binary by hand": hand, "against `python -m tjunction` by hand": python}


def check_sweep_overhead() -> None:
    path = BOOK / "using" / "scale_out.md"
    ratios = sweep_ratios()
    for line, _, rows in find_table(path, ["", "rounds", "sweep / by hand, median", "range"]):
        for r in rows[1:]:
            v = ratios.get(r[0])
            if not v:
                errors.append(f"{rel(path)}:{line}: no rounds in {rel(SWEEP_LOG)} for `{r[0]}`")
                continue
            w = f"{rel(path)}:{line}: `{r[0]}`"
            expect(w, "rounds", r[1], str(len(v)), rel(SWEEP_LOG))
            expect_rounding(w, "median", strip_code(r[2]), statistics.median(v), rel(SWEEP_LOG))
            lo, hi = NUM.findall(r[3])
            expect_rounding(w, "low", lo, min(v), rel(SWEEP_LOG))
            expect_rounding(w, "high", hi, max(v), rel(SWEEP_LOG))
    hand = ratios["against the binary by hand"]
    m = re.search(r"a sweep takes (\d+\.\d+)× \(median of (\d+) rounds\)", (ROOT / "README.md").read_text(encoding="utf-8"))
    if not m:
        errors.append("README.md: the Scale-out section quotes no sweep overhead (`a sweep takes N× (median of R rounds)`)")
    elif hand:
        expect("README.md", "sweep overhead rounds", m.group(2), str(len(hand)), rel(SWEEP_LOG))
        expect_rounding("README.md", "sweep overhead median", m.group(1), statistics.median(hand), rel(SWEEP_LOG))


VECTORISE_LOG = ROOT / "docs" / "record" / "bench-2026-12-21b.log"


def vectorise_rounds():
    """Per benchmark (`ego`, `social`) and build (`base`, `new3`): each
    round's samples/s, from the log of the 2026-12-21 vectorisation."""
    out, cur = {}, None
    for line in VECTORISE_LOG.read_text(encoding="utf-8").splitlines():
        m = re.match(r"== round (\d+) (\w+) (\w+)", line)
        if m:
            cur = (m.group(3), m.group(2), int(m.group(1)))
            continue
        m = re.match(r"train_(?:agent_)?samples_per_s: (\d+)", line)
        if m and cur:
            out.setdefault(cur[0], {}).setdefault(cur[1], {})[cur[2]] = float(m.group(1))
    return out


VECTORISE = vectorise_rounds()


def vectorise_ratios(kind: str) -> list[float]:
    """The per-round ratios of `kind` (`ego`, `social`): new3 over base."""
    r = VECTORISE[kind]
    return [r["new3"][i] / r["base"][i] for i in r["base"] if i in r["new3"]]


def vectorise_ratio(kind: str) -> float:
    """The median per-round ratio of `kind`."""
    return statistics.median(vectorise_ratios(kind))


def check_vectorise() -> None:
    """The performance page's before/after table of 2026-12-21."""
    path = BOOK / "performance.md"
    kinds = {"`bench-train --updates 30`": "ego", "`bench-train --social`": "social"}
    for line, _, rows in find_table(path, ["benchmark", "a7d24e9 (median, range)"]):
        for r in rows[1:]:
            kind = kinds.get(r[0])
            if kind is None:
                errors.append(f"{rel(path)}:{line}: unknown benchmark row `{r[0]}`")
                continue
            w, src = f"{rel(path)}:{line}: {r[0]}", rel(VECTORISE_LOG)
            base, new = VECTORISE[kind]["base"], VECTORISE[kind]["new3"]
            if len(base) != 8 or sorted(base) != sorted(new):
                errors.append(f"{src}: expected 8 paired rounds of `{kind}`, found {len(base)} / {len(new)}")
            for cell, v in ((r[1], list(base.values())), (r[2], list(new.values()))):
                q = NUM.findall(cell)
                for qq, x in zip(q, (statistics.median(v), min(v), max(v))):
                    expect_rounding(w, "k samples/s (median, low, high)", qq, k(x), src)
            ratios = vectorise_ratios(kind)
            for qq, x in zip(NUM.findall(r[3]), (statistics.median(ratios), min(ratios), max(ratios))):
                expect_rounding(w, "per-round ratio (median, low, high)", qq, x, src)


def main() -> int:
    for check in (check_readme, check_cross_eval, check_seeds, check_ceiling, check_dial, check_validation, check_vae, check_performance, check_sweep_overhead, check_vectorise):
        try:
            check()
        except (KeyError, AttributeError, IndexError, ValueError) as e:
            errors.append(f"{check.__name__}: a table could not be read ({type(e).__name__}: {e})")
    for e in errors:
        print(e, file=sys.stderr)
    print(f"{checked} figures checked, {len(errors)} mismatches")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Writes the book's page of shipped checkpoints, docs/src/drivers/checkpoints.md,
from their manifests (policies/checkpoints/*.json), so that the page says what
the manifests say and nothing retyped.

Usage:
  python3 docs/gen_drivers.py           # (re)write the page
  python3 docs/gen_drivers.py --check   # exit 1 if the committed page differs
"""

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CHECKPOINTS = ROOT / "policies" / "checkpoints"
REPORTS = ROOT / "policies" / "reports"
PAGE = ROOT / "docs" / "src" / "drivers" / "checkpoints.md"
# The book's links stay inside docs/src (so `mdbook serve` shows them): these folders of the
# repository are linked into it as `docs/src/checkpoints` and `docs/src/reports`.
IN_BOOK = {CHECKPOINTS: "../checkpoints", REPORTS: "../reports"}


def book_link(p: Path) -> str:
    """`p`'s link from the page, through the folder linked into the book."""
    return f"{IN_BOOK[p.parent]}/{p.name}"

ROLE = {
    "ego": "ego driver",
    "social_guides": "social driver",
    "social_meta": "social driver",
    "social_a2c": "social driver",
    "vae": "trait inference (inside an ego)",
}
# The order of the page: trait inference, egos, social drivers.
KIND_ORDER = ["vae", "ego", "social_guides", "social_meta", "social_a2c"]


def value(v) -> str:
    """A manifest value as the manifest has it (JSON text), for a table cell."""
    if isinstance(v, str):
        text = v
    else:
        text = json.dumps(v, ensure_ascii=False)
    return text.replace("|", "\\|").replace("\n", " ")


def code(v) -> str:
    return f"`{value(v)}`"


def flatten(d, prefix=""):
    """(dotted key, value) of every scalar or scalar list below `d`, in the
    manifest's order; lists of objects come back whole (rendered as tables)."""
    out = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.extend(flatten(v, key + "."))
        else:
            out.append((key, v))
    return out


def is_rows(v) -> bool:
    return isinstance(v, list) and v and all(isinstance(x, dict) for x in v)


def rows_table(rows) -> list[str]:
    cols = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join(value(r.get(c, "")) for c in cols) + " |")
    return lines


def fields_table(pairs) -> list[str]:
    """A key/value table; lists of objects follow it as their own tables."""
    lines = ["| field | value |", "|---|---|"]
    later = []
    for k, v in pairs:
        if is_rows(v):
            lines.append(f"| `{k}` | {len(v)} rows, below |")
            later.append((k, v))
        else:
            lines.append(f"| `{k}` | {value(v)} |")
    for k, v in later:
        lines += ["", f"`{k}`:", ""] + rows_table(v)
    return lines


def what_it_is(m: dict, by_name: dict) -> str:
    """One sentence from the manifest's own fields."""
    kind, notes, model = m["kind"], m.get("notes") or {}, m.get("model") or {}
    if kind == "vae":
        users = sorted(n for n, o in by_name.items() if (o.get("notes") or {}).get("vae") == m["name"])
        s = (
            f"Trait VAE over {model.get('steps')}-step history windows ({model.get('feat_dim')} features per step), "
            f"latent dimension {model.get('latent_dim')}, trained on {notes.get('train_windows')} windows "
            f"of `{notes.get('data')}`"
        )
        if users:
            s += "; the trait inference of " + ", ".join(f"`{u}`" for u in users)
        return s + "."
    if kind == "ego":
        traits = notes.get("traits")
        if isinstance(traits, dict):
            s = f"PPO ego fed one-hot trait labels ({traits.get('method')})"
        elif notes.get("vae") not in (None, "none"):
            s = f"PPO ego with the latent means of the frozen trait VAE `{notes.get('vae')}`"
        else:
            s = "PPO ego without trait inference"
        social = notes.get("social")
        if social in (None, "idm"):
            s += ", trained among IDM cars"
        else:
            s += (
                f", trained with the learned set `{social}` in a share {notes.get('social_episode_prob')} "
                "of the episodes, IDM cars in the rest"
            )
        sel = notes.get("selection")
        if isinstance(sel, dict) and isinstance(sel.get("chosen"), dict):
            s += (
                f"; the shipped weights are those of update {sel['chosen'].get('updates')} of "
                f"{notes.get('updates')}, chosen on validation episodes"
            )
        return s + "."
    stage = notes.get("stage") or {}
    ego = notes.get("ego")
    if kind == "social_guides":
        return (
            f"Guiding policies, one pair of heads per β̄ in {value(stage.get('guides'))}, "
            f"trained with {str(stage.get('algorithm')).upper()} against `{ego}`."
        )
    if kind == "social_meta":
        lo, hi = (stage.get("beta") or [None, None])[:2]
        if stage.get("guides"):
            reg = (
                f"regularised towards the guides `{stage.get('guides')}` "
                f"(w_reg = {stage.get('w_reg')}, d = {stage.get('guide_distance')})"
            )
        else:
            reg = f"without guides (w_reg = {stage.get('w_reg')}): the ablation"
        return (
            f"Meta-policy π(a | o, β) with β ~ U[{lo}, {hi}], {reg}, "
            f"trained with {str(stage.get('algorithm')).upper()} against `{ego}`."
        )
    if kind == "social_a2c":
        return f"A2C driver for β = {stage.get('beta', model.get('beta'))}, trained against `{ego}`."
    return f"A checkpoint of kind `{kind}`."


def report_links(name: str) -> str:
    found = [p for p in (REPORTS / f"{name}_train.png", REPORTS / f"{name}_train.csv") if p.is_file()]
    return ", ".join(f"[`{p.relative_to(ROOT)}`]({book_link(p)})" for p in found)


def generate() -> str:
    manifests = []
    for path in sorted(CHECKPOINTS.glob("*.json")):
        if ".resume" in path.name:
            continue  # a training run's resume state, not a checkpoint
        m = json.loads(path.read_text(encoding="utf-8"))
        weights = path.with_suffix(".safetensors")
        manifests.append((path, weights, m))
    by_name = {m["name"]: m for _, _, m in manifests}

    def order(item):
        m = item[2]
        k = m["kind"]
        beta = (m.get("model") or {}).get("beta")
        return (KIND_ORDER.index(k) if k in KIND_ORDER else len(KIND_ORDER), beta if beta is not None else 0, m["name"])

    manifests.sort(key=order)
    out = [
        "<!-- Generated by docs/gen_drivers.py from policies/checkpoints/*.json: do not edit by hand. -->",
        "",
        "# The shipped checkpoints",
        "",
        "Every checkpoint in `policies/checkpoints/` is a pair: the weights (`NAME.safetensors`) and a JSON",
        "manifest (`NAME.json`) that records what the model is (its kind and sizes, enough to rebuild it",
        "before loading the weights) and how it was made: the command line, the git revision of the code,",
        "the training seed, the samples, the wall time and an evaluation. This page is generated from the",
        "manifests (`python3 docs/gen_drivers.py`; CI runs it with `--check`), so every field below is",
        "the manifest's own. `samples` counts ego steps for an ego, agent-samples (valid car steps) for a",
        "social driver and window presentations (windows × epochs) for a VAE. A revision ending in `-dirty`",
        "was built from a tree with uncommitted changes. How the drivers learn and how they were chosen is",
        "in [Ego drivers](egos.md) and [Learned social drivers](social.md).",
        "",
        "| checkpoint | role | kind | samples | wall time (s) | seed | revision |",
        "|---|---|---|---|---|---|---|",
    ]
    for _, _, m in manifests:
        out.append(
            f"| [`{m['name']}`](#{m['name']}) | {ROLE.get(m['kind'], m['kind'])} | `{m['kind']}` "
            f"| {m['samples']} | {m['wall_time_s']} | {m['seed']} | `{m.get('git_rev', '')}` |"
        )
    out += [
        "",
    ]
    for path, weights, m in manifests:
        name = m["name"]
        out += [f"## {name}", "", what_it_is(m, by_name), ""]
        size = weights.stat().st_size if weights.is_file() else None
        out += [
            "| | |",
            "|---|---|",
            f"| role | {ROLE.get(m['kind'], m['kind'])} (kind `{m['kind']}`) |",
            f"| command | {code(m.get('command', ''))} |",
            f"| revision | `{m.get('git_rev', '')}` |",
            f"| seed | {m['seed']} |",
            f"| samples | {m['samples']} |",
            f"| wall time | {m['wall_time_s']} s |",
            f"| files | [`{path.relative_to(ROOT)}`]({book_link(path)})"
            + (f", `{weights.relative_to(ROOT)}` ({size} bytes)" if size is not None else "")
            + " |",
        ]
        links = report_links(name)
        if links:
            out.append(f"| training curves | {links} |")
        out.append("")
        for key, title in (("evaluation", "Evaluation"), ("notes", "Training notes"), ("model", "Model")):
            section = m.get(key)
            if isinstance(section, dict) and section:
                out += [f"**{title}** (the manifest's `{key}`):", ""]
                out += fields_table(flatten(section))
                out.append("")
    return "\n".join(out).rstrip() + "\n"


def main() -> int:
    text = generate()
    if "--check" in sys.argv[1:]:
        old = PAGE.read_text(encoding="utf-8") if PAGE.is_file() else ""
        if old != text:
            print(
                f"{PAGE.relative_to(ROOT)} is stale: it differs from what the manifests in "
                f"{CHECKPOINTS.relative_to(ROOT)} give; run `python3 docs/gen_drivers.py` and commit it",
                file=sys.stderr,
            )
            return 1
        print(f"{PAGE.relative_to(ROOT)} matches the manifests")
        return 0
    PAGE.parent.mkdir(parents=True, exist_ok=True)
    PAGE.write_text(text, encoding="utf-8")
    print(f"wrote {PAGE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

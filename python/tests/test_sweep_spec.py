"""Sweep specs and the finished-run rule, without Ray; and the in-process
command line (tjunction.run / train / cross_eval)."""

import json

import pytest

import tjunction
from tjunction.sweep import Spec, TrainRun, run_finished

BASE = {"out": "o", "seeds": [0, 1], "train": [{"name": "ego_x", "command": "train-ego", "args": ["--samples", "500"]}]}


def test_spec_expands_runs_times_seeds():
    s = Spec.from_dict(BASE)
    assert [(r.name, r.seed, r.budget) for r in s.train] == [("ego_x", 0, 500), ("ego_x", 1, 500)]
    other = TrainRun("ego_x", "train-ego", ("--samples", "600"), 0)
    assert s.train[0].flags_id != other.flags_id, "the run directory is named by the flags"
    assert s.train[0].flags_id == s.train[1].flags_id and s.train[0].label.endswith("/seed0")


@pytest.mark.parametrize(
    "change, message",
    [
        ({"bogus": 1}, "unknown sweep spec keys"),
        ({"seeds": [1, 1]}, "distinct"),
        ({"train": [{"name": "x", "command": "eval"}]}, "not a training subcommand"),
        ({"train": [{"name": "x", "command": "train-ego", "args": ["--seed", "3"]}]}, "sets --seed itself"),
        ({"train": [{"command": "train-ego"}]}, "needs"),
        ({"cross_eval": {"egos": ["nobody"]}}, "unknown egos"),
    ],
)
def test_bad_specs_are_clear_errors(change, message):
    with pytest.raises(ValueError, match=message):
        Spec.from_dict({**BASE, **change})


def test_finished_means_the_manifest_reached_its_budget(tmp_path):
    run = TrainRun("ego_x", "train-ego", ("--samples", "500"), 0)
    d = run.dir(tmp_path)
    d.mkdir(parents=True)
    assert not run_finished(run, tmp_path)
    (d / "ego_x.safetensors").write_bytes(b"")
    (d / "ego_x.json").write_text(json.dumps({"samples": 499}))
    assert not run_finished(run, tmp_path), "a checkpoint written along the way is not a finished run"
    (d / "ego_x.json").write_text(json.dumps({"samples": 500}))
    assert run_finished(run, tmp_path)


def test_run_in_process(tmp_path, capsys):
    tjunction.run(["eval", "--help"])
    assert "--episodes" in capsys.readouterr().out
    with pytest.raises(ValueError, match="unexpected argument"):
        tjunction.run(["eval", "--no-such-flag"])
    with pytest.raises(ValueError, match="training subcommand"):
        tjunction.train(["eval"])
    for name in tjunction.shipped_checkpoints():
        tjunction._core.export_checkpoint(name, str(tmp_path))
    reports = tmp_path / "reports"
    tjunction.cross_eval(
        ["--egos", "liu2022", "--socials", "idm", "--episodes", "20", "--checkpoints", str(tmp_path), "--reports", str(reports)]
    )
    r = tjunction.evaluate("ego_liu2022", "idm", episodes=20)
    row = (reports / "cross_eval.csv").read_text().splitlines()[1].split(",")
    assert row[:2] == ["liu2022", "idm"] and row[2] == f"{r['success']['p']:.3f}"

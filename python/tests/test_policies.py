"""The shipped drivers from Python: ``evaluate`` gives the CLI's numbers,
and ``load_policy`` acting on observation batches drives as the Rust
evaluator does."""

import csv

import numpy as np
import pytest

import tjunction


def _cross_eval_row(root, ego, social):
    with open(root / "policies/reports/cross_eval.csv") as f:
        for row in csv.DictReader(f):
            if row["ego"] == ego and row["social"] == social:
                return row
    raise KeyError((ego, social))


def test_evaluate_equals_the_cli_cell(repo_root):
    # `tjunction-policies cross-eval` wrote this cell with `eval`'s code and
    # defaults: 500 episodes from the evaluation base seed, con_prob 0.75.
    row = _cross_eval_row(repo_root, "liu2022", "idm")
    r = tjunction.evaluate("ego_liu2022", "idm", episodes=500)
    got = [f"{r[k]['p']:.3f}" for k in ("success", "collision", "timeout")]
    assert got == [row["success"], row["collision"], row["timeout"]]
    assert len(r["outcomes"]) == 500
    assert r["success"]["lo"] < r["success"]["p"] < r["success"]["hi"]


@pytest.mark.parametrize("ego", ["ego_liu2022", "ego_ma2020"])
def test_policy_on_observations_drives_as_the_evaluator(ego):
    n = 40
    base = tjunction._core.LAYOUT["EVAL_SEED_BASE"]
    ref = tjunction.evaluate(ego, "idm", episodes=n)["outcomes"]
    # Evaluation episode k is the world seeded derive_seed(base, k): world
    # k's first episode here.
    seeds = [tjunction.derive_seed(base, k) for k in range(n)]
    venv = tjunction.TJunctionVectorEnv(num_envs=n, latents=ego)
    obs, _ = venv.reset(seed=seeds)
    b = {"outcome": venv._info["outcome"]}
    pol = tjunction.load_policy(ego)
    outcome = [None] * n
    first = np.ones(n, dtype=bool)
    for _ in range(501):
        a = pol.act(obs, first=first)
        first[:] = False
        obs, *_ = venv.step(a)
        for i in np.flatnonzero(b["outcome"] >= 0):
            if outcome[i] is None:
                outcome[i] = tjunction._spaces.OUTCOMES[int(b["outcome"][i])]
        if all(o is not None for o in outcome):
            break
    assert outcome == ref


def test_social_policy_acts_on_parallel_env_observations():
    par = tjunction.parallel_env(beta=3.0)
    obs, _ = par.reset(seed=4)
    pol = tjunction.load_policy("social_meta")
    state = {}
    steps = 0
    while par.agents and steps < 500:
        cars = [a for a in par.agents if a != "ego"]
        actions = {"ego": 1}
        if cars:
            batch = {k: np.stack([obs[a][k] for a in cars]) for k in obs[cars[0]]}
            h = np.stack([state.get(a, np.zeros(pol.hidden_size, np.float32)) for a in cars])
            acts, probs, h = pol.step(batch, h)
            assert probs.shape == (len(cars), 3) and np.allclose(probs.sum(1), 1, atol=1e-5)
            for i, a in enumerate(cars):
                actions[a], state[a] = int(acts[i]), h[i]
        obs, *_ = par.step(actions)
        steps += 1
    assert steps > 10


def test_a2c_set_picks_the_network_of_each_beta():
    pol = tjunction.load_policy("a2c_u-3_3")
    rng = np.random.default_rng(0)
    obs = {"self": rng.normal(size=(7, 4)), "nodes": rng.normal(size=(7, 13, 6)), "mask": np.ones((7, 13))}
    betas = np.arange(-3, 4, dtype=np.float32)
    _, probs_set, _ = pol.step({**obs, "beta": betas}, pol.initial_state(7))
    for i, b in enumerate(range(-3, 4)):
        one = tjunction.load_policy(f"social_a2c_b{b}")
        _, p, _ = one.step({k: v[i : i + 1] for k, v in obs.items()} | {"beta": betas[i : i + 1]}, one.initial_state(1))
        assert np.allclose(p[0], probs_set[i], atol=1e-6)


def test_the_ego_plan_is_an_ego_by_name(tmp_path):
    # It drives an episode among meta-policy cars through the evaluator...
    r = tjunction.evaluate("ego_plan", "meta", episodes=1)
    assert len(r["outcomes"]) == 1
    # ...and without its model of the drivers it says which checkpoint it lacks.
    with pytest.raises(ValueError, match="social_meta"):
        tjunction.evaluate("ego_plan", "idm", episodes=1, checkpoints=str(tmp_path))


def test_benchmark_gives_a_shipped_ego_its_row_and_any_callable_the_evaluators_episodes(repo_root, tmp_path):
    # A shipped ego through the benchmark: its cell of cross_eval.csv, digit for digit.
    r = tjunction.benchmark("ego_liu2022", sets=["idm"], dial=[-1.0, 2.0], progress=False)
    row = _cross_eval_row(repo_root, "liu2022", "idm")
    assert r.to_csv().splitlines()[1] == ",".join(row[k] for k in ("ego", "social", "success", "collision", "timeout", "ood"))
    assert r.rows[0]["success_lo"] < r.rows[0]["success"] < r.rows[0]["success_hi"]
    # Its dial: the meta-policy's cars all at one β, the rows of dial.csv digit for digit.
    shipped = (repo_root / "policies" / "reports" / "dial.csv").read_text().splitlines()
    want = [l for l in shipped if l.startswith("meta,liu2022,-1,") or l.startswith("meta,liu2022,2,")]
    assert r.dial_to_csv().splitlines()[1:] == want, (r.dial_to_csv(), want)
    assert "| liu2022 | " in r.to_markdown().split("The dial")[1]
    # An ego that reads latent traits, among learned cars, through its Python Policy: its cell too.
    ours = tjunction.benchmark("ego_ours", sets=["meta"], dial=False, progress=False)
    row = _cross_eval_row(repo_root, "ours", "meta")
    assert ours.to_csv().splitlines()[1] == ",".join(row[k] for k in ("ego", "social", "success", "collision", "timeout", "ood"))
    # A numpy driver that always goes gets the built-in `fast` ego's numbers.
    fast = tjunction.benchmark(lambda obs: np.full(len(obs["self"]), 2), sets=["idm", "meta"], episodes=30, name="numpy_fast", dial=False, progress=False)
    for row in fast.rows:
        ref = tjunction.evaluate("fast", row["social"], episodes=30)
        assert [row[k] for k in ("success", "collision", "timeout")] == [ref[k]["p"] for k in ("success", "collision", "timeout")]
        assert row["ood"]
    md = fast.to_markdown()
    assert "| numpy_fast |" in md and "| ours |" in md and "clairvoyant" in md
    fast.plot(tmp_path / "b.png")
    assert (tmp_path / "b.png").stat().st_size > 1000
    fast.to_csv(tmp_path / "b.csv")
    assert (tmp_path / "b.csv").read_text().startswith("ego,social,success,collision,timeout,ood\n")


def test_benchmark_refuses_tuned_seeds_and_bad_actions():
    base = tjunction._core.LAYOUT["VALIDATION_SEED_BASES"][0]
    with pytest.raises(ValueError, match="validation base"):
        tjunction.benchmark("ego_liu2022", seed=base)
    with pytest.raises(ValueError, match="training seed"):
        tjunction.benchmark("ego_liu2022", seed=tjunction.load_policy("ego_liu2022").manifest["seed"])
    with pytest.raises(ValueError, match=r"shape \(3,\); expected \(1,\)"):
        tjunction.benchmark(lambda obs: np.zeros(3, dtype=np.int64), sets=["idm"], episodes=1, progress=False)
    with pytest.raises(ValueError, match="dtype float64"):
        tjunction.benchmark(lambda obs: np.zeros(len(obs["self"])), sets=["idm"], episodes=1, progress=False)
    with pytest.raises(ValueError, match="not one of 0, 1, 2"):
        tjunction.benchmark(lambda obs: np.full(len(obs["self"]), 7), sets=["idm"], episodes=1, progress=False)
    with pytest.raises(ValueError, match="unknown social sets"):
        tjunction.benchmark("ego_liu2022", sets=["nope"])
    with pytest.raises(ValueError, match="dial β"):
        tjunction.benchmark("ego_liu2022", sets=["idm"], dial=[float("nan")])

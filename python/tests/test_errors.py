"""Bad input reaches Python as an exception carrying the Rust message."""

import numpy as np
import pytest

import tjunction


def test_out_of_range_beta():
    with pytest.raises(ValueError, match="β|beta"):
        tjunction.TJunctionEnv(social="meta", beta=100.0)
    with pytest.raises(ValueError, match="lo must not exceed hi"):
        tjunction.TJunctionEnv(social="meta", beta=(3.0, -1.0))
    pol = tjunction.load_policy("social_meta")
    obs = {"self": np.zeros((1, 4)), "nodes": np.zeros((1, 13, 6)), "mask": np.zeros((1, 13)), "beta": [np.inf]}
    with pytest.raises(ValueError, match="out of range"):
        pol.act(obs)


def test_unknown_social_set():
    with pytest.raises(ValueError, match="unknown social set `nope`.*meta"):
        tjunction.TJunctionEnv(social="nope")
    with pytest.raises(ValueError, match="unknown social set"):
        tjunction.evaluate("ego_ours", "nope", episodes=1)


def test_bad_config():
    with pytest.raises(ValueError, match="con_prob.*probability"):
        tjunction.TJunctionEnv(con_prob=2.0)
    with pytest.raises(ValueError, match="unknown reward preset"):
        tjunction.TJunctionEnv(reward="fast")
    with pytest.raises(ValueError, match="learned_prob > 0 needs a learned social set"):
        tjunction._core.VecEnv(1, 0, "idm", {"learned_prob": 0.5})
    with pytest.raises(ValueError, match="unknown scenario option `speed`"):
        tjunction._core.VecEnv(1, 0, "idm", {"speed": 1})
    with pytest.raises(ValueError, match="num_envs"):
        tjunction.TJunctionVectorEnv(num_envs=0)


def test_bad_actions():
    env = tjunction.TJunctionEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action 3 of env 0 is not one of 0, 1, 2"):
        env.step(3)
    venv = tjunction.TJunctionVectorEnv(num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="3 actions for 2 environments"):
        venv.step(np.zeros(3, dtype=np.int64))
    par = tjunction.parallel_env()
    par.reset(seed=0)
    with pytest.raises(ValueError, match="no action for agents"):
        par.step({})


def test_unknown_and_corrupt_checkpoints(tmp_path):
    with pytest.raises(ValueError, match="no shipped checkpoint `ego_nope`"):
        tjunction.load_policy("ego_nope")
    with pytest.raises(ValueError, match="reading manifest .*ego_x.json"):
        tjunction.load_policy("ego_x", checkpoints=str(tmp_path))
    (tmp_path / "ego_x.json").write_text("{not json")
    (tmp_path / "ego_x.safetensors").write_bytes(b"\x00" * 16)
    with pytest.raises(ValueError, match="parsing manifest .*ego_x.json"):
        tjunction.load_policy("ego_x", checkpoints=str(tmp_path))
    # A real manifest with corrupt weights: the checkpoint is named.
    manifest = tjunction.load_policy("ego_ours").manifest
    manifest["name"] = "ego_x"
    import json

    (tmp_path / "ego_x.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="ego_x"):
        tjunction.load_policy("ego_x", checkpoints=str(tmp_path))
    with pytest.raises(ValueError, match="ego_x"):
        tjunction.evaluate("ego_x", episodes=1, checkpoints=str(tmp_path))


def test_ego_that_infers_traits_needs_latents():
    env = tjunction.TJunctionVectorEnv(num_envs=2)
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match='latents="ego_ours"'):
        tjunction.load_policy("ego_ours").act(obs)


def test_spawn_cap_is_a_clear_error():
    par = tjunction.parallel_env(max_cars=2)
    with pytest.raises(RuntimeError, match="more than max_cars=2"):
        par.reset(seed=0)
        for _ in range(500):
            if not par.agents:
                par.reset()
            par.step({a: 2 for a in par.agents})


def test_calls_out_of_order_and_non_integer_actions_are_refused():
    env = tjunction.TJunctionEnv()
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(0)
    env.reset(seed=0)
    for bad in (1.5, 1.0, True, np.float32(2.0), np.array([0, 1])):
        with pytest.raises((TypeError, ValueError), match="integer|one action"):
            env.step(bad)
    # The env is usable after a rejected call, and takes integer kinds.
    for a in (np.int64(2), np.array(1), 0):
        env.step(a)
    term = trunc = False
    while not (term or trunc):
        _, _, term, trunc, _ = env.step(2)
    with pytest.raises(RuntimeError, match="episode has ended"):
        env.step(0)
    env.reset()
    env.step(0)

    venv = tjunction.TJunctionVectorEnv(num_envs=4)
    with pytest.raises(RuntimeError, match="before reset"):
        venv.step(np.zeros(4, dtype=np.int64))
    venv.reset(seed=0)
    with pytest.raises(TypeError, match="dtype float64"):
        venv.step(np.array([0.5, 1, 2, 0]))
    venv.step(np.array([0, 1, 2, 0]))

    par = tjunction.parallel_env()
    with pytest.raises(RuntimeError, match="call reset"):
        par.step({"ego": 0})
    par.reset(seed=0)
    with pytest.raises(ValueError, match=r"not in this step: \['car_99'\]"):
        par.step({**{a: 0 for a in par.agents}, "car_99": 0})
    with pytest.raises(TypeError, match="integer"):
        par.step({a: 1.5 for a in par.agents})
    par.step({a: 0 for a in par.agents})

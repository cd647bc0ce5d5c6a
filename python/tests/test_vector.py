"""The vector environment: spaces and registration, NEXT_STEP autoreset,
and N worlds in one call equal to N single environments."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import tjunction


def test_make_vec_gives_our_vector_env():
    envs = gym.make_vec(tjunction.ENV_ID, num_envs=8)
    assert isinstance(envs.unwrapped, tjunction.TJunctionVectorEnv)
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert envs.num_envs == 8
    assert envs.single_action_space == gym.spaces.Discrete(3)
    assert envs.action_space == gym.spaces.MultiDiscrete([3] * 8)
    obs, info = envs.reset(seed=0)
    assert envs.observation_space.contains(obs)
    assert obs["nodes"].shape == (8, 12, 4)
    obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
    assert rew.shape == (8,) and term.dtype == bool and trunc.dtype == bool
    assert info["betas"].shape == (8, 12)


@pytest.mark.parametrize("social", ["idm", "meta"])
def test_vector_env_equals_single_envs(social):
    n, steps = 4, 700
    seeds = [100 + i for i in range(n)]
    venv = tjunction.TJunctionVectorEnv(num_envs=n, social=social)
    singles = [tjunction.TJunctionEnv(social=social) for _ in range(n)]
    vobs, _ = venv.reset(seed=seeds)
    sobs = [e.reset(seed=s)[0] for e, s in zip(singles, seeds)]
    rng = np.random.default_rng(0)
    ended = [False] * n
    episodes_done = 0
    for _ in range(steps):
        for i in range(n):
            for k in sobs[i]:
                assert np.array_equal(vobs[k][i], sobs[i][k])
        actions = rng.integers(0, 3, size=n)
        vobs, vrew, vterm, vtrunc, _ = venv.step(actions)
        for i, e in enumerate(singles):
            if ended[i]:
                # NEXT_STEP: this step reset world i; the single env resets.
                sobs[i], _ = e.reset()
                assert vrew[i] == 0.0 and not vterm[i] and not vtrunc[i]
                ended[i] = False
                continue
            sobs[i], r, term, trunc, _ = e.step(int(actions[i]))
            assert (np.float32(r), term, trunc) == (vrew[i], bool(vterm[i]), bool(vtrunc[i]))
            if term or trunc:
                ended[i] = True
                episodes_done += 1
    assert episodes_done >= n, "the check crossed episode boundaries"


def test_vector_buffers_are_reused():
    venv = tjunction.TJunctionVectorEnv(num_envs=3)
    obs1, _ = venv.reset(seed=1)
    obs2, *_ = venv.step(np.zeros(3, dtype=np.int64))
    assert obs1["nodes"] is obs2["nodes"], "no per-step allocation: the same buffer every step"
    flat = venv._core.buffers()["obs"]
    assert all(np.shares_memory(v, flat) for v in obs2.values()), "views of the one flat buffer Rust writes"


def test_vector_info_outcome_and_betas():
    venv = tjunction.TJunctionVectorEnv(num_envs=16, social="meta")
    venv.reset(seed=5)
    seen = set()
    for _ in range(600):
        _, _, term, trunc, info = venv.step(np.full(16, 2))
        seen |= set(info["outcome"][term | trunc].tolist())
        b = info["betas"]
        assert np.all(np.isnan(b) | ((b >= -1.0) & (b <= 3.0))), "meta's β ~ U[-1, 3]"
    assert seen and -1 not in seen
    assert 1 in seen, "a full-speed ego collides sometimes"


def test_step_block_takes_the_same_steps_as_one_call_each():
    """The bench's Rust-side timing steps the worlds exactly as ``step`` does."""
    block = np.random.default_rng(4).integers(0, 3, size=(40, 3), dtype=np.int64)
    a = tjunction.TJunctionVectorEnv(num_envs=3, social="meta")
    b = tjunction.TJunctionVectorEnv(num_envs=3, social="meta")
    a.reset(seed=11)
    b.reset(seed=11)
    for row in block:
        a.step(row)
    seconds = b._core.step_block(block)
    assert seconds > 0
    assert [a._core.state_hash(e) for e in range(3)] == [b._core.state_hash(e) for e in range(3)]
    for k, v in a._core.buffers().items():
        np.testing.assert_array_equal(v, b._core.buffers()[k], err_msg=k)
    with pytest.raises(ValueError, match=r"expected \[T, 3\]"):
        b._core.step_block(np.zeros((4, 2), dtype=np.int64))

"""The peers' own test suites on our environments: Gymnasium's env checker
and PettingZoo's parallel API and seed tests."""

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import tjunction


@pytest.mark.parametrize("social", ["idm", "meta"])
def test_gymnasium_check_env_unwrapped(social):
    check_env(tjunction.TJunctionEnv(social=social), skip_render_check=True)


@pytest.mark.parametrize("social", ["idm", "a2c_u-3_3"])
def test_gymnasium_check_env_through_make(social):
    env = gym.make(tjunction.ENV_ID, social=social)
    check_env(env.unwrapped, skip_render_check=True)
    # make's own wrappers (order enforcing, passive checker) on a full episode.
    env.reset(seed=3)
    for _ in range(600):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            break
    assert term or trunc, "an episode ends within its 500-step limit"


def test_gymnasium_check_env_with_latents():
    check_env(tjunction.TJunctionEnv(latents="ego_ours"), skip_render_check=True)


@pytest.mark.parametrize("learned_prob", [0.0, 1.0, 0.5])
def test_pettingzoo_parallel_api(learned_prob):
    parallel_api_test(tjunction.parallel_env(learned_prob=learned_prob), num_cycles=1000)


@pytest.mark.parametrize("learned_prob", [0.0, 1.0])
def test_pettingzoo_parallel_seed(learned_prob):
    parallel_seed_test(lambda: tjunction.parallel_env(learned_prob=learned_prob), num_cycles=500)

"""Frames for Python: ``render_mode="rgb_array"`` draws the scene on the CPU
in the viewer's colours; Gymnasium's own checker and frame wrappers take it."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tjunction


def test_a_frame_is_an_rgb_image_of_the_scene_that_moves():
    env = tjunction.TJunctionEnv(social="meta", render_mode="rgb_array")
    env.reset(seed=3)
    first = env.render()
    assert first.shape == (252, 600, 3) and first.dtype == np.uint8
    for _ in range(20):
        env.step(2)
    later = env.render()
    assert not np.array_equal(first, later)
    # The ego's blue is in the frame, and the same state draws the same frame.
    assert (later == np.array([40, 100, 230], dtype=np.uint8)).all(axis=2).any()
    again = tjunction.TJunctionEnv(social="meta", render_mode="rgb_array")
    again.reset(seed=3)
    for _ in range(20):
        again.step(2)
    assert np.array_equal(again.render(), later)
    # Without a render mode nothing is drawn.
    plain = tjunction.TJunctionEnv()
    plain.reset(seed=0)
    assert plain.render() is None


def test_the_vector_env_renders_every_world_and_odd_modes_are_refused():
    venv = tjunction.TJunctionVectorEnv(num_envs=3, render_mode="rgb_array")
    venv.reset(seed=1)
    frames = venv.render()
    assert len(frames) == 3 and all(f.shape == (252, 600, 3) for f in frames)
    with pytest.raises(ValueError, match="rgb_array"):
        tjunction.TJunctionEnv(render_mode="human")


def test_gymnasiums_checker_and_frame_wrappers_take_it():
    check_env(tjunction.TJunctionEnv(render_mode="rgb_array"))
    env = gym.wrappers.RenderCollection(gym.make(tjunction.ENV_ID, render_mode="rgb_array"))
    env.reset(seed=0)
    for _ in range(5):
        env.step(1)
    frames = env.render()
    assert len(frames) == 6 and frames[0].shape == (252, 600, 3)

"""A random ego among the learned meta-policy cars, one environment and then
a batch of 256 stepped in one call."""

import gymnasium as gym
import numpy as np

import tjunction  # noqa: F401  (registers tjunction/TJunction-v0)

env = gym.make("tjunction/TJunction-v0", social="meta")
obs, info = env.reset(seed=0)
outcomes = []
while len(outcomes) < 20:
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    if terminated or truncated:
        outcomes.append(info["outcome"])
        obs, info = env.reset()
print("single env, 20 episodes:", {o: outcomes.count(o) for o in set(outcomes)})

envs = gym.make_vec("tjunction/TJunction-v0", num_envs=256, social="meta")
obs, info = envs.reset(seed=0)
ended = np.zeros(5, dtype=np.int64)  # success, collision, offroad, timeout, deadlock
for _ in range(2000):
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    done = terminated | truncated
    np.add.at(ended, info["outcome"][done], 1)
print("vector env, 256 worlds x 2000 steps:", dict(zip(["success", "collision", "offroad", "timeout", "deadlock"], ended.tolist())))

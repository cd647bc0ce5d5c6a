"""Stable-Baselines3 PPO on ``TJunctionEnv`` (an example: it needs torch and
stable-baselines3, which the tests do not install).

    pip install stable-baselines3
    python python/examples/sb3_ppo.py --steps 200000
"""

import argparse

import gymnasium as gym
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

import tjunction

p = argparse.ArgumentParser()
p.add_argument("--steps", type=int, default=200_000)
p.add_argument("--social", default="idm", help="idm or a learned set: " + ", ".join(tjunction.SOCIAL_SETS))
args = p.parse_args()

# SB3 wants flat Box observations: flatten the Dict.
env = make_vec_env(
    lambda: gym.wrappers.FlattenObservation(tjunction.TJunctionEnv(social=args.social)),
    n_envs=8,
    seed=0,
)
model = PPO("MlpPolicy", env, n_steps=256, batch_size=512, verbose=1, seed=0)
model.learn(total_timesteps=args.steps)

test = gym.wrappers.FlattenObservation(tjunction.TJunctionEnv(social=args.social))
outcomes = []
obs, _ = test.reset(seed=1)
while len(outcomes) < 100:
    action, _ = model.predict(obs, deterministic=True)
    obs, _, terminated, truncated, info = test.step(int(action))
    if terminated or truncated:
        outcomes.append(info["outcome"])
        obs, _ = test.reset()
print({o: outcomes.count(o) / len(outcomes) for o in set(outcomes)})
print("for scale, the shipped ego_ours:", tjunction.evaluate("ego_ours", args.social, episodes=100)["success"])

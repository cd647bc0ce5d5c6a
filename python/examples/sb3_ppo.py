"""A Stable-Baselines3 PPO ego trained on ``TJunctionEnv`` and put through
the paper's evaluation with ``tjunction.benchmark`` (an example: it needs
torch and stable-baselines3, which the tests do not install).

    pip install stable-baselines3
    # among IDM cars
    python python/examples/sb3_ppo.py --traffic idm --steps 300000 --out runs/sb3_idm
    # the paper's training mix of the robust ego: half the worlds among IDM
    # cars, half among the meta-policy's cars (β ~ U[-1, 3])
    python python/examples/sb3_ppo.py --traffic mix --steps 300000 --out runs/sb3_mix

Each run writes the model (``model.zip``), its benchmark rows
(``benchmark.csv``, ``benchmark.md``, ``benchmark.png``) and ``run.json``
(the command, budget, seeds and wall times) into ``--out``.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

import tjunction

p = argparse.ArgumentParser()
p.add_argument("--steps", type=int, default=300_000, help="training steps (all worlds together)")
p.add_argument("--traffic", choices=["idm", "mix"], default="idm",
               help="idm: IDM cars only; mix: half the worlds IDM, half the meta-policy (the robust ego's mix)")
p.add_argument("--envs", type=int, default=8)
p.add_argument("--seed", type=int, default=0, help="SB3's seed; the worlds are seeded from it too")
p.add_argument("--episodes", type=int, default=500, help="benchmark episodes per social set")
p.add_argument("--out", type=Path, required=True)
p.add_argument("--train-only", action="store_true", help="train and save the model, benchmark it later")
args = p.parse_args()
args.out.mkdir(parents=True, exist_ok=True)
# One thread: the machine's other core runs the worlds' learned cars.
torch.set_num_threads(1)

socials = ["idm"] * args.envs if args.traffic == "idm" else ["idm", "meta"] * (args.envs // 2)
# SB3 seeds world i with seed + i: training episodes, never the benchmark's
# (its base is the evaluation base, which no training seed reaches).
env = DummyVecEnv([(lambda s=s: tjunction.TJunctionEnv(social=s)) for s in socials])
saved = args.out / "model.zip"
if saved.exists():
    # A model this command trained before (delete it to train again).
    model = PPO.load(saved, env=env)
    train_s = json.loads((args.out / "train.json").read_text())["train_wall_s"]
    print(f"loaded {saved}", file=sys.stderr)
else:
    model = PPO("MultiInputPolicy", env, n_steps=256, batch_size=512, verbose=0, seed=args.seed)
    t0 = time.time()
    model.learn(total_timesteps=args.steps, progress_bar=False)
    train_s = time.time() - t0
    model.save(saved)
    (args.out / "train.json").write_text(json.dumps({"command": " ".join(sys.argv), "train_wall_s": train_s}))
    print(f"trained {args.steps} steps in {train_s:.0f} s ({args.steps / train_s:.0f} steps/s)", file=sys.stderr)
if args.train_only:
    sys.exit(0)

name = f"sb3_ppo_{args.traffic}"
trained_on = ["idm"] if args.traffic == "idm" else ["idm", "meta"]
t0 = time.time()
r = tjunction.benchmark(model, name=name, trained_on=trained_on, episodes=args.episodes)
bench_s = time.time() - t0
r.to_csv(args.out / "benchmark.csv")
(args.out / "benchmark.md").write_text(r.to_markdown())
r.plot(args.out / "benchmark.png")
(args.out / "run.json").write_text(json.dumps({
    "command": " ".join(sys.argv),
    "traffic": socials,
    "steps": args.steps,
    "seed": args.seed,
    "world_seeds": [args.seed + i for i in range(len(socials))],
    "ppo": {"policy": "MultiInputPolicy", "n_steps": 256, "batch_size": 512, "n_envs": len(socials)},
    "train_wall_s": train_s,
    "benchmark_wall_s": bench_s,
    "episodes_per_set": args.episodes,
    "versions": {"stable_baselines3": __import__("stable_baselines3").__version__, "torch": torch.__version__,
                 "tjunction": tjunction.__version__},
}, indent=2))
print(r.to_markdown())

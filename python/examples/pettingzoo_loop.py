"""The paper's POSG in PettingZoo: every social car an agent, driven here by
the shipped meta-policy at β = +3 (cooperative), each car's recurrent state
kept under its agent id; the ego follows a simple rule (go when few cars are
near), since the shipped egos read trait latents that the vector env computes
(``TJunctionVectorEnv(latents="ego_ours")``)."""

import numpy as np

import tjunction

env = tjunction.parallel_env(beta=3.0)
cars = tjunction.load_policy("social_meta")
obs, infos = env.reset(seed=0)
state = {}
total = {}
while env.agents:
    actions = {"ego": 1 if obs["ego"]["mask"].sum() > 4 else 2}
    names = [a for a in env.agents if a != "ego"]
    if names:
        batch = {k: np.stack([obs[a][k] for a in names]) for k in obs[names[0]]}
        h = np.stack([state.get(a, np.zeros(cars.hidden_size, np.float32)) for a in names])
        acts, _, h = cars.step(batch, h)
        for i, a in enumerate(names):
            actions[a], state[a] = int(acts[i]), h[i]
    obs, rewards, terminations, truncations, infos = env.step(actions)
    for a, r in rewards.items():
        total[a] = total.get(a, 0.0) + r
print("ego outcome:", infos["ego"]["outcome"], "after", infos["ego"]["episode_step"], "steps")
print("cars that took part:", len(total) - 1, "mean car return:", np.mean([v for k, v in total.items() if k != "ego"]))

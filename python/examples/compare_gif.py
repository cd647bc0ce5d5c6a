"""An animated episode made with ``render_mode="rgb_array"``: the compare
mode of ``liu2022`` (top) and ``ours`` (bottom) among the learned set
``meta`` on one seed, the frames drawn on the CPU, written as a GIF (needs
Pillow, which the tests do not install).

    pip install pillow
    python python/examples/compare_gif.py --seed 3 --out docs/src/screenshots/compare.gif
"""

import argparse

import numpy as np
from PIL import Image

import tjunction

p = argparse.ArgumentParser()
p.add_argument("--seed", type=int, default=3)
p.add_argument("--social", default="meta")
p.add_argument("--every", type=int, default=2, help="keep every k-th step's frame")
p.add_argument("--out", default="compare.gif")
args = p.parse_args()

runs = []
for ego in ("ego_liu2022", "ego_ours"):
    env = tjunction.TJunctionEnv(social=args.social, latents=ego, render_mode="rgb_array")
    obs, _ = env.reset(seed=args.seed)
    pol = tjunction.load_policy(ego)
    frames, done, outcome = [env.render()], False, None
    while not done:
        a = int(pol.act({k: v[None] for k, v in obs.items()})[0])
        obs, _, term, trunc, info = env.step(a)
        done, outcome = term or trunc, info["outcome"]
        frames.append(env.render())
    runs.append(frames)
    print(f"{ego}: {outcome} after {len(frames) - 1} steps")

# Both egos in the same traffic, one above the other; the one that ended first holds its last frame.
n = max(len(f) for f in runs)
gap = np.full((6, runs[0][0].shape[1], 3), 20, dtype=np.uint8)
images = []
for t in range(0, n, args.every):
    top, bottom = (f[min(t, len(f) - 1)] for f in runs)
    images.append(Image.fromarray(np.concatenate([top, gap, bottom])))
images[0].save(args.out, save_all=True, append_images=images[1:], duration=100 * args.every, loop=0, optimize=True)
print(f"wrote {args.out} ({len(images)} frames)")

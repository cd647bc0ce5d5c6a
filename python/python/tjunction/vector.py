"""``TJunctionVectorEnv``: N worlds stepped in one Rust call, as a
``gymnasium.vector.VectorEnv``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ._spaces import ego_space, ego_views, make_worlds


class TJunctionVectorEnv(VectorEnv):
    """``num_envs`` T-intersection worlds with one ego each, stepped together
    with the GIL released.

    Takes the options of :class:`tjunction.TJunctionEnv`. Autoreset is
    Gymnasium's ``NEXT_STEP``: the step after an episode ends resets that
    world (its action is ignored; reward 0). ``reset(seed=s)`` seeds world
    ``i`` with ``s + i`` (a list seeds each world), and world ``i`` then
    replays exactly what ``TJunctionEnv().reset(seed=s + i)`` and its next
    resets play.

    The arrays ``step`` and ``reset`` return are the environment's own
    buffers, allocated once and overwritten by the next call (no per-step
    allocation): copy what you keep. ``info`` holds ``outcome`` (int8: −1
    running, 0 success, 1 collision, 2 off-road, 3 timeout), ``episode_step``
    and ``betas`` ``[N, 12]``.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        num_envs: int = 1,
        social: str = "idm",
        con_prob: float | None = None,
        beta: Any = None,
        reward: str | None = None,
        latents: str | None = None,
        checkpoints: str | None = None,
        render_mode: str | None = None,
    ):
        self.num_envs = int(num_envs)
        self._core = make_worlds(
            self.num_envs, social, con_prob, beta, reward, latents, checkpoints, render_mode, "TJunctionVectorEnv"
        )
        b = self._core.buffers()
        n = self.num_envs
        self._obs = ego_views(b["obs"], b["latents"] if latents else None, n)
        self._reward, self._term, self._trunc = b["reward"], b["terminated"], b["truncated"]
        self._info = {
            "outcome": b["outcome"],
            "episode_step": b["episode_step"],
            "betas": b["betas"].reshape(n, -1),
        }
        self.single_observation_space = ego_space(latents is not None)
        self.single_action_space = gym.spaces.Discrete(3)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self._seeded = False
        self.social = social
        self.render_mode = render_mode

    def render(self):
        """With ``render_mode="rgb_array"``: a tuple of one ``H × W × 3``
        uint8 frame per world (252 × 600), drawn on the CPU; otherwise None."""
        if self.render_mode != "rgb_array":
            return None
        return tuple(self._core.render(e) for e in range(self.num_envs))

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """Starts an episode in every world (see the class docs for seeds)."""
        if seed is None and not self._seeded:
            super().reset(seed=None)
            seed = int(self.np_random.integers(0, 2**62))
        if isinstance(seed, (list, tuple)):
            seeds = [int(s) for s in seed]
            super().reset(seed=seeds[0] if seeds else None)
        elif seed is not None:
            super().reset(seed=int(seed))
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = None
        self._core.reset(seeds)
        self._seeded = True
        return self._obs, self._info

    def step(self, actions):
        """Steps every world with ``actions`` ``[N]`` (integers 0, 1 or 2);
        refused before the first ``reset()``."""
        if not self._seeded:
            raise RuntimeError("TJunctionVectorEnv.step() before reset(): call reset() first")
        actions = np.asarray(actions)
        if actions.dtype.kind not in "iu":
            raise TypeError(
                f"actions must be integers 0, 1 or 2 (desired speed 0, 0.5, 3 m/s), got dtype {actions.dtype}"
            )
        self._core.step(actions)
        return self._obs, self._reward, self._term, self._trunc, self._info

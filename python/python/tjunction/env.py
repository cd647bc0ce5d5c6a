"""``TJunctionEnv``: one ego among a social set, as a ``gymnasium.Env``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from . import _core
from ._spaces import LATENT_DIM, MAX_SOCIAL, OUTCOMES, ego_space, int_action, make_worlds

_L = _core.LAYOUT
_SELF, _MASK = _L["EGO_SELF_DIM"], _L["EGO_MASK_OFFSET"]
_NODES_SHAPE = (_L["EGO_NODES"], _L["EGO_NODE_DIM"])
_LAT_SHAPE = (MAX_SOCIAL, LATENT_DIM)


class TJunctionEnv(gym.Env):
    """One ego driver at the uncontrolled T-intersection among a social set.

    Args:
        social: ``"idm"`` (the built-in IDM drivers with their traits) or a
            learned set of the cross-evaluation (``"meta"``,
            ``"meta_wo_guides"``, ``"a2c_u-1_3"``, ``"meta_u-3_3"``,
            ``"a2c_u-3_3"``), driven by the shipped checkpoints.
        con_prob: P(conservative) of spawned IDM cars (default 0.75).
        beta: the β distribution of learned cars, replacing the set's own:
            a number, a list (uniform over it) or ``(lo, hi)`` (uniform).
        reward: the ego's reward preset, ``"paper"`` (``method.md`` §2:
            goal +3, collision −3, 0.05·|v|/3 per step) or ``"liu2022"``.
        latents: add the ``latents`` observation, inferred by the trait
            inference of this checkpoint (``"ego_liu2022"``, ``"ego_ours"``,
            ``"ego_ma2020"``, ``"vae"``, ...): what those egos read.
        checkpoints: a checkpoint directory to load drivers from instead of
            the shipped ones.

    Actions are ``Discrete(3)``: desired speed 0, 0.5 or 3 m/s. An episode
    ends with success, collision or off-road (``terminated``) or after 500
    steps (``truncated``). ``info`` has ``outcome`` (None while running),
    the flags ``success``, ``collision``, ``offroad``, ``timeout``, the β of
    every learned car (``betas``, ``{slot: β}`` over slots 1..12) and the
    ``episode_step``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        social: str = "idm",
        con_prob: float | None = None,
        beta: Any = None,
        reward: str | None = None,
        latents: str | None = None,
        checkpoints: str | None = None,
        render_mode: str | None = None,
    ):
        self._core = make_worlds(1, social, con_prob, beta, reward, latents, checkpoints, render_mode, "TJunctionEnv")
        b = self._core.buffers()
        self._flat, self._latents = b["obs"], b["latents"]
        self._reward, self._term, self._trunc = b["reward"], b["terminated"], b["truncated"]
        self._outcome, self._step, self._betas = b["outcome"], b["episode_step"], b["betas"]
        self._has_latents = latents is not None
        self.observation_space = ego_space(self._has_latents)
        self.action_space = gym.spaces.Discrete(3)
        self._act = np.zeros(1, dtype=np.int64)
        self._seeded = False
        # None before the first reset, then whether the episode has ended.
        self._ended: bool | None = None
        self.social = social
        self.render_mode = render_mode

    def _obs(self) -> dict:
        # One copy of the flat row, then views of it (the step's hot path).
        f = self._flat.copy()
        obs = {"self": f[:_SELF], "nodes": f[_SELF:_MASK].reshape(_NODES_SHAPE), "mask": f[_MASK:]}
        if self._has_latents:
            obs["latents"] = self._latents.copy().reshape(_LAT_SHAPE)
        return obs

    def _info(self) -> dict:
        o = OUTCOMES[self._outcome.item()]
        betas = self._betas.tolist()
        return {
            "outcome": o,
            "success": o == "success",
            "collision": o == "collision" or o == "deadlock",
            "offroad": o == "offroad",
            "timeout": o == "timeout",
            # NaN marks slots without a learned car (x != x only for NaN).
            "betas": {k + 1: b for k, b in enumerate(betas) if b == b},
            "episode_step": self._step.item(),
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Starts an episode; ``reset(seed=s)`` plays the world seeded ``s``
        and restarts the stream (the ``k``-th reset after it plays
        ``derive_seed(s, k)``)."""
        super().reset(seed=seed)
        if seed is not None:
            self._core.reset([int(seed)])
            self._seeded = True
        elif not self._seeded:
            self._core.reset([int(self.np_random.integers(0, 2**63))])
            self._seeded = True
        else:
            self._core.reset(None)
        self._ended = False
        return self._obs(), self._info()

    def render(self):
        """With ``render_mode="rgb_array"``: the scene as an ``H × W × 3``
        uint8 frame (252 × 600) in the viewer's colours, drawn on the CPU;
        otherwise None."""
        if self.render_mode != "rgb_array":
            return None
        return self._core.render(0)

    def step(self, action):
        """One step of 0.1 s with the ego's desired speed ``action`` (an
        integer 0, 1 or 2). Refused before the first ``reset()`` and after
        the episode has ended, until the next ``reset()``."""
        if self._ended is None:
            raise RuntimeError("TJunctionEnv.step() before reset(): call reset() first")
        if self._ended:
            raise RuntimeError(
                "the episode has ended (terminated or truncated): call reset() before stepping again"
            )
        self._act[0] = int_action(action)
        self._core.step(self._act)
        term, trunc = self._term.item(), self._trunc.item()
        self._ended = term or trunc
        return self._obs(), self._reward.item(), term, trunc, self._info()


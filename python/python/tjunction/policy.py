"""Shipped drivers in Python: ``load_policy`` and ``evaluate``."""

from __future__ import annotations

import json

import numpy as np

from . import _core
from ._spaces import EGO_OBS_DIM, LATENT_DIM, MAX_SOCIAL, SOCIAL_OBS_DIM


def _rows(obs: dict, width: int) -> np.ndarray:
    """Flat observation rows ``[B, width]`` from a batched observation dict."""
    s = np.asarray(obs["self"], dtype=np.float32)
    if s.ndim == 1:
        raise ValueError("act() takes a batch: give arrays with a leading batch axis (obs[None] for one)")
    b = s.shape[0]
    rows = np.concatenate(
        [s.reshape(b, -1), np.asarray(obs["nodes"], np.float32).reshape(b, -1), np.asarray(obs["mask"], np.float32).reshape(b, -1)],
        axis=1,
    )
    if rows.shape[1] != width:
        raise ValueError(f"observation rows have {rows.shape[1]} values, this policy reads {width}")
    return np.ascontiguousarray(rows)


class Policy:
    """A checkpoint acting on batches of observations.

    ``act(obs)`` takes a batched observation dict (as
    :class:`tjunction.TJunctionVectorEnv` returns, or social agents'
    observations stacked) and returns greedy actions ``[B]``. The policy is
    recurrent: it keeps one state row per batch row, which ``first`` (a
    bool ``[B]``, true where an episode starts) resets; a new batch size
    resets all. ``step(obs, state)`` is the same without kept state.
    """

    def __init__(self, name: str, checkpoints: str | None = None):
        self._p = _core.ObsPolicy(name, checkpoints)
        self.name = name
        self.kind = self._p.kind
        self.hidden_size = self._p.hidden_size
        self.needs_latents = self._p.needs_latents
        self._state: np.ndarray | None = None

    @property
    def manifest(self) -> dict:
        """The checkpoint's manifest (how it was trained), where shipped."""
        try:
            return json.loads(_core.manifest(self.name))
        except ValueError:
            return {}

    def initial_state(self, batch: int) -> np.ndarray:
        """Zeros: the state at an episode start, ``[batch, hidden_size]``."""
        return np.zeros((batch, self.hidden_size), dtype=np.float32)

    def step(self, obs: dict, state: np.ndarray):
        """Actions ``[B]``, probabilities ``[B, 3]`` and the next state."""
        if self.kind == "ego":
            rows = _rows(obs, EGO_OBS_DIM)
            lat = obs.get("latents")
            if lat is not None:
                lat = np.ascontiguousarray(np.asarray(lat, np.float32).reshape(rows.shape[0], MAX_SOCIAL * LATENT_DIM))
            return self._p.step(rows, np.ascontiguousarray(state, np.float32), latents=lat)
        rows = _rows(obs, SOCIAL_OBS_DIM)
        if "beta" not in obs:
            raise ValueError("a social driver reads each agent's `beta`")
        beta = np.ascontiguousarray(np.asarray(obs["beta"], np.float32).reshape(-1))
        return self._p.step(rows, np.ascontiguousarray(state, np.float32), beta=beta)

    def act(self, obs: dict, first=None) -> np.ndarray:
        """Greedy actions ``[B]`` for a batch, the recurrent state kept."""
        b = np.asarray(obs["self"]).shape[0]
        if self._state is None or self._state.shape[0] != b:
            self._state = self.initial_state(b)
        if first is not None:
            self._state[np.asarray(first, dtype=bool)] = 0.0
        actions, _, self._state = self.step(obs, self._state)
        return actions

    def reset(self):
        """Forgets the kept state."""
        self._state = None

    def __repr__(self) -> str:
        return f"tjunction.Policy({self.name!r}, kind={self.kind!r})"


def load_policy(name: str, checkpoints: str | None = None) -> Policy:
    """A shipped checkpoint (``ego_ours``, ``ego_liu2022``, ``ego_ma2020``,
    ``ego_ours_wo_guides``, ``social_meta``, ``social_meta_wo_guides``,
    ``social_guides``, ``social_a2c_b{-3..3}``, or the A2C sets
    ``a2c_u-1_3`` / ``a2c_u-3_3``), or one from ``checkpoints``."""
    return Policy(name, checkpoints)


def evaluate(
    ego: str,
    social: str = "idm",
    episodes: int = 500,
    seed: int | None = None,
    con_prob: float = 0.75,
    checkpoints: str | None = None,
) -> dict:
    """``ego`` (a checkpoint's name, ``wait``, ``fast``, ``random``, or
    ``ego_plan``, the ego that reads each car's β and plans) among the
    social set ``social`` over seeded episodes: the code of
    ``tjunction-policies eval``, so the same seed gives its numbers.
    Returns ``success``, ``collision``, ``timeout`` (``{p, lo, hi}``, 95%
    Wilson intervals), ``mean_time_to_goal_s`` and each episode's outcome."""
    if seed is None:
        seed = _core.LAYOUT["EVAL_SEED_BASE"]
    return _core.evaluate(ego, social, episodes, seed, con_prob, checkpoints)

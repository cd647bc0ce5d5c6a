"""Observation spaces and the views that shape the extension's flat rows.

The ego's observation (``shared/spec/method.md`` §3; coordinate by
coordinate in the book's *Observations* chapter) is one flat row of 64
floats in Rust; Python sees it as a ``Dict`` of ``Box``es:

- ``self`` ``[4]``: the ego's own position (x, y) and velocity (vx, vy) in
  the world frame, positions divided by ``POS_SCALE`` = 20 m, velocities by
  ``VEL_SCALE`` = 3 m/s;
- ``nodes`` ``[12, 4]``: per social slot (slot k + 1 at row k), the car's
  position relative to the ego and its velocity (same scales; zeros for an
  empty slot);
- ``mask`` ``[12]``: 1.0 where the slot holds a car;
- ``latents`` ``[12, 2]`` (only with ``latents=``): each car's inferred
  trait, from the trait inference of the checkpoint named (a VAE's latent
  mean, or the one-hot labels of ``ego_ma2020``'s classifier).

A social agent's observation is its own 95-float row in its lane's frame:
``self`` ``[4]`` (position and velocity along its lane, scaled as above,
its own β, 1.0 on the lower lane), ``nodes`` ``[13, 6]`` (every other
vehicle, the ego's node first: relative position and velocity, that car's
β, 1.0 for the ego), ``mask`` ``[13]``, and ``beta`` ``[1]``, its own
preference again, the conditioning input of the meta-policy.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from . import _core

L = _core.LAYOUT
EGO_OBS_DIM: int = L["EGO_OBS_DIM"]
SOCIAL_OBS_DIM: int = L["SOCIAL_OBS_DIM"]
MAX_SOCIAL: int = L["MAX_SOCIAL"]
LATENT_DIM: int = L["LATENT_DIM"]
BETA_LIMIT: float = L["BETA_LIMIT"]

_INF = np.float32(np.inf)


def _box(shape, low=-_INF, high=_INF) -> spaces.Box:
    return spaces.Box(low=np.float32(low), high=np.float32(high), shape=shape, dtype=np.float32)


def ego_space(latents: bool) -> spaces.Dict:
    """The ego's observation space (with ``latents`` when asked)."""
    d = {
        "self": _box((L["EGO_SELF_DIM"],)),
        "nodes": _box((L["EGO_NODES"], L["EGO_NODE_DIM"])),
        "mask": _box((L["EGO_NODES"],), 0.0, 1.0),
    }
    if latents:
        d["latents"] = _box((MAX_SOCIAL, LATENT_DIM))
    return spaces.Dict(d)


def social_space() -> spaces.Dict:
    """A social agent's observation space."""
    return spaces.Dict(
        {
            "self": _box((L["SOCIAL_SELF_DIM"],)),
            "nodes": _box((L["SOCIAL_NODES"], L["SOCIAL_NODE_DIM"])),
            "mask": _box((L["SOCIAL_NODES"],), 0.0, 1.0),
            "beta": _box((1,), -BETA_LIMIT, BETA_LIMIT),
        }
    )


def ego_views(flat: np.ndarray, latents: np.ndarray | None, n: int | None) -> dict:
    """Views of ``n`` ego rows (``n=None``: one row, unbatched)."""
    rows = flat.reshape(-1, EGO_OBS_DIM)
    no, mo = L["EGO_NODES_OFFSET"], L["EGO_MASK_OFFSET"]
    d = {
        "self": rows[:, : L["EGO_SELF_DIM"]],
        "nodes": rows[:, no:mo].reshape(-1, L["EGO_NODES"], L["EGO_NODE_DIM"]),
        "mask": rows[:, mo:EGO_OBS_DIM],
    }
    if latents is not None and latents.size:
        d["latents"] = latents.reshape(-1, MAX_SOCIAL, LATENT_DIM)
    if n is None:
        d = {k: v[0] for k, v in d.items()}
    return d


def social_views(rows: np.ndarray, beta: np.ndarray) -> dict:
    """Views of social rows ``[B, 95]`` with their β ``[B]`` (batched)."""
    no, mo = L["SOCIAL_NODES_OFFSET"], L["SOCIAL_MASK_OFFSET"]
    return {
        "self": rows[:, : L["SOCIAL_SELF_DIM"]],
        "nodes": rows[:, no:mo].reshape(-1, L["SOCIAL_NODES"], L["SOCIAL_NODE_DIM"]),
        "mask": rows[:, mo:SOCIAL_OBS_DIM],
        "beta": beta.reshape(-1, 1),
    }


def scenario(
    con_prob=None, beta=None, reward=None, learned_prob=None, time_limit=None, idm_noise=None, reset_con_prob=None
) -> dict:
    """The scenario options dict the extension reads (unset keys keep Rust's defaults)."""
    opts = {
        "con_prob": con_prob,
        "beta": beta,
        "reward": reward,
        "learned_prob": learned_prob,
        "time_limit": time_limit,
        "idm_noise": idm_noise,
        "reset_con_prob": reset_con_prob,
    }
    return {k: v for k, v in opts.items() if v is not None}


def make_worlds(num_envs: int, social, con_prob, beta, reward, latents, checkpoints, render_mode, who: str):
    """The Rust worlds behind an environment, from the options every
    environment class takes."""
    if render_mode not in (None, "rgb_array"):
        raise ValueError(
            f"{who} renders render_mode='rgb_array' (frames drawn on the CPU) or nothing; "
            f"got {render_mode!r} (for a window, use the viewer: tjunction-app)"
        )
    opts = scenario(con_prob=con_prob, beta=beta, reward=reward)
    return _core.VecEnv(num_envs, 0, social, opts, checkpoints, latents)


OUTCOMES = {-1: None, 0: "success", 1: "collision", 2: "offroad", 3: "timeout", 4: "deadlock"}


def int_action(action) -> int:
    """``action`` as the integer it names; a float, a bool or an array of
    more than one value is refused (a float would be truncated silently)."""
    if isinstance(action, np.ndarray):
        if action.size != 1:
            raise ValueError(f"one action is needed, got an array of shape {action.shape}")
        action = action.reshape(())[()]
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
        raise TypeError(f"an action must be an integer 0, 1 or 2, got {action!r} ({type(action).__name__})")
    return int(action)

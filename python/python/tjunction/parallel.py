"""``parallel_env()``: the T-intersection as the paper's POSG, every car an
agent, as a ``pettingzoo.ParallelEnv``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv

from . import _core
from ._spaces import (
    EGO_OBS_DIM,
    MAX_SOCIAL,
    OUTCOMES,
    SOCIAL_OBS_DIM,
    ego_space,
    ego_views,
    int_action,
    scenario,
    social_space,
)

_L = _core.LAYOUT


class TJunctionParallelEnv(ParallelEnv):
    """Every vehicle an agent: the ego (``"ego"``) and each social car the
    caller drives, under a fresh id (``"car_0"``, ``"car_1"``, ... never
    reused within an episode).

    Args:
        learned_prob: share of spawned social cars the caller drives (as
            agents); the others follow their IDM traits and are part of the
            environment. Default 1.0: every car is an agent.
        beta: the β distribution of agent cars (default ``(-1, 3)``, the
            meta-policy's ``U[−1, 3]``): a number, a list or ``(lo, hi)``.
        con_prob: P(conservative) of the trait each car is drawn with.
        reward: the reward preset (``"paper"`` or ``"liu2022"``).
        max_cars: the cap on cars per episode, which fixes
            ``possible_agents`` (``"ego"`` and ``car_0 .. car_{max_cars-1}``);
            an episode that spawns more raises ``RuntimeError``. At the
            default density an episode spawns about 25 cars, rarely 40.

    A social agent observes its own row (:func:`tjunction._spaces.social_space`),
    its ``beta`` included, and gets the reward r^i + β·r⁰; it is terminated in
    the step it leaves (it reached the end of its lane, or collided) and is
    gone from ``agents`` after. When the ego's episode ends (terminated on
    success, collision or off-road, truncated at the 500-step limit) every
    remaining car is truncated. ``infos["ego"]`` carries the outcome.
    """

    metadata = {"name": "tjunction_v0", "render_modes": []}

    def __init__(
        self,
        learned_prob: float = 1.0,
        beta: Any = (-1.0, 3.0),
        con_prob: float | None = None,
        reward: str | None = None,
        max_cars: int = 128,
        render_mode: str | None = None,
    ):
        if render_mode is not None:
            raise ValueError("parallel_env renders nothing itself: use the viewer (tjunction-app)")
        if max_cars < 1:
            raise ValueError("max_cars must be at least 1")
        opts = scenario(con_prob=con_prob, beta=beta, reward=reward, learned_prob=learned_prob)
        self._core = _core.AgentWorld(0, opts)
        self._b = self._core.buffers()
        self.max_cars = int(max_cars)
        self.possible_agents = ["ego"] + [f"car_{i}" for i in range(self.max_cars)]
        ego_sp = ego_space(False)
        self._obs_spaces = {"ego": ego_sp}
        self._act_spaces = {"ego": gym.spaces.Discrete(3)}
        for a in self.possible_agents[1:]:
            self._obs_spaces[a] = social_space()
            self._act_spaces[a] = gym.spaces.Discrete(3)
        self.agents: list[str] = []
        self._slot_agent: dict[int, str] = {}
        self._agent_beta: dict[str, float] = {}
        self._next_car = 0
        self._seed: int | None = None
        self._episode = 0
        self._social_actions = np.zeros(MAX_SOCIAL, dtype=np.int64)

    def observation_space(self, agent: str):
        return self._obs_spaces[agent]

    def action_space(self, agent: str):
        return self._act_spaces[agent]

    # -- observations ----------------------------------------------------
    def _observe(self, agents, departed=None) -> dict:
        b = self._b
        out = {}
        # A car that left in this step is no longer in the scene (its slot
        # may hold a new car already): its last observation is empty.
        for agent, beta in (departed or {}).items():
            out[agent] = {k: np.zeros(s.shape, np.float32) for k, s in self._obs_spaces[agent].spaces.items()}
            out[agent]["beta"][0] = beta
        if "ego" in agents:
            out["ego"] = ego_views(b["ego_obs"].copy(), None, None)
        rows = b["social_obs"].copy().reshape(MAX_SOCIAL, SOCIAL_OBS_DIM)
        beta = b["beta"].copy()
        no, mo = _L["SOCIAL_NODES_OFFSET"], _L["SOCIAL_MASK_OFFSET"]
        for slot, agent in self._slot_agent.items():
            if agent in agents:
                r = rows[slot - 1]
                out[agent] = {
                    "self": r[: _L["SOCIAL_SELF_DIM"]],
                    "nodes": r[no:mo].reshape(_L["SOCIAL_NODES"], _L["SOCIAL_NODE_DIM"]),
                    "mask": r[mo:SOCIAL_OBS_DIM],
                    "beta": beta[slot : slot + 1],
                }
        return out

    def _admit_new_cars(self) -> list[str]:
        b = self._b
        new = []
        for slot in np.flatnonzero(b["spawned"] & b["external"]):
            slot = int(slot)
            if self._next_car >= self.max_cars:
                raise RuntimeError(
                    f"this episode spawned more than max_cars={self.max_cars} agent cars: "
                    "make the environment with a larger max_cars"
                )
            agent = f"car_{self._next_car}"
            self._next_car += 1
            self._slot_agent[slot] = agent
            self._agent_beta[agent] = float(b["beta"][slot])
            new.append(agent)
        return new

    def _info(self, agent: str, slot: int) -> dict:
        if agent == "ego":
            o = OUTCOMES[int(self._core.outcome)]
            return {"outcome": o, "episode_step": int(self._core.step_count)}
        return {"slot": slot, "beta": self._agent_beta[agent]}

    # -- API -------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Starts an episode; ``reset(seed=s)`` plays the world seeded ``s``
        and restarts the stream (the ``k``-th reset after it plays
        ``derive_seed(s, k)``)."""
        if seed is not None:
            self._seed, self._episode = int(seed), 0
        elif self._seed is None:
            self._seed, self._episode = int(np.random.SeedSequence().generate_state(1, np.uint64)[0]), 0
        else:
            self._episode += 1
        self._core.reset(_core.episode_seed(self._seed, self._episode))
        self._slot_agent = {}
        self._agent_beta = {}
        self._next_car = 0
        self._admit_new_cars()
        self.agents = ["ego"] + list(self._slot_agent.values())
        obs = self._observe(self.agents)
        slots = {a: s for s, a in self._slot_agent.items()}
        infos = {a: self._info(a, slots.get(a, 0)) for a in self.agents}
        return obs, infos

    def step(self, actions: dict):
        """Steps every agent with ``actions`` (one per agent in ``agents``)."""
        if not self.agents:
            raise RuntimeError("no agents to step (before the first reset() or after the episode ended): call reset() first")
        unknown = [a for a in actions if a not in self.agents]
        if unknown:
            raise ValueError(f"actions for agents that are not in this step: {unknown} (agents: {self.agents})")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for agents {missing}")
        self._social_actions[:] = 0
        for slot, agent in self._slot_agent.items():
            self._social_actions[slot - 1] = int_action(actions[agent])
        ended = self._core.step(int_action(actions["ego"]), self._social_actions)
        b = self._b
        before = list(self.agents)
        rewards, terms, truncs = {}, {}, {}
        slot_of = {a: s for s, a in self._slot_agent.items()}
        gone = []
        for agent in before:
            slot = slot_of.get(agent, 0) if agent != "ego" else 0
            rewards[agent] = float(b["reward"][slot])
            done = bool(b["done"][slot]) if agent != "ego" else False
            terms[agent], truncs[agent] = done, False
            if done:
                gone.append(agent)
        outcome = OUTCOMES[int(self._core.outcome)]
        if ended:
            terms["ego"] = outcome != "timeout"
            truncs["ego"] = outcome == "timeout"
            for agent in before:
                if agent != "ego" and not terms[agent]:
                    truncs[agent] = True
        infos = {a: self._info(a, slot_of.get(a, 0)) for a in before}
        departed = {a: infos[a]["beta"] for a in gone}
        for agent in gone:
            del self._slot_agent[slot_of[agent]]
        new = [] if ended else self._admit_new_cars()
        for agent in new:
            rewards[agent], terms[agent], truncs[agent] = 0.0, False, False
        slot_of = {a: s for s, a in self._slot_agent.items()}
        for agent in new:
            infos[agent] = self._info(agent, slot_of[agent])
        obs = self._observe(set(before) | set(new), departed)
        if ended:
            self.agents = []
        else:
            self.agents = [a for a in before if a not in gone] + new
        return obs, rewards, terms, truncs, infos

    def state(self) -> np.ndarray:
        """The ego's flat observation row (a global view of the scene)."""
        return self._b["ego_obs"].copy()

    def close(self):
        pass


def parallel_env(**kwargs) -> TJunctionParallelEnv:
    """The PettingZoo ``ParallelEnv`` (see :class:`TJunctionParallelEnv`)."""
    return TJunctionParallelEnv(**kwargs)

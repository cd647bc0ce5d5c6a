"""Type stubs of the Rust extension ``tjunction._core``."""

from os import PathLike
from typing import Any, Final

import numpy as np
import numpy.typing as npt

LAYOUT: Final[dict[str, Any]]
SCENARIO_KEYS: Final[list[str]]
SOCIAL_SETS: Final[list[str]]
__version__: Final[str]

_Path = str | PathLike[str]

class VecEnv:
    """N worlds with one ego each, stepped in one call (NEXT_STEP autoreset)."""

    def __init__(
        self,
        num_envs: int,
        seed: int = 0,
        social: str = "idm",
        config: dict[str, Any] | None = None,
        checkpoints: _Path | None = None,
        latents: str | None = None,
    ) -> None: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def has_latents(self) -> bool: ...
    def buffers(self) -> dict[str, np.ndarray]:
        """``obs`` [N*64] f32, ``latents`` [N*24] f32, ``reward`` [N] f32,
        ``terminated``/``truncated`` [N] bool, ``outcome`` [N] i8,
        ``episode_step`` [N] i32, ``betas`` [N*12] f32."""
    def reset(self, seeds: list[int] | None = None) -> None: ...
    def step(self, actions: npt.ArrayLike) -> None: ...
    def state_hash(self, e: int) -> int: ...
    def step_block(self, actions: npt.NDArray[np.int64]) -> float:
        """Steps once per row of ``actions`` ``[T, N]`` in one call; the seconds it took, timed in Rust."""
    def render(self, e: int, width: int = 600, height: int = 252, mirror: bool = True) -> np.ndarray:
        """World ``e`` as an ``height × width × 3`` uint8 frame, drawn on the CPU."""

class BenchRun:
    """One social set's evaluation episodes (the evaluator's own), stepped from Python."""

    def __init__(
        self,
        social: str,
        episodes: int,
        seed: int,
        con_prob: float = 0.75,
        latents: str | None = None,
        checkpoints: _Path | None = None,
        beta: float | None = None,
    ) -> None:
        """With ``beta``: a cell of the dial, every car driven by the learned driver ``social`` (meta,
        meta_wo_guides, a2c, guides) at that β."""
    @property
    def num_worlds(self) -> int: ...
    def buffers(self) -> dict[str, np.ndarray]:
        """``obs`` [N*64] f32, ``latents`` [N*24] f32, ``first`` [N] bool, ``running`` [N] bool."""
    def observe(self) -> None: ...
    def step(self, actions: npt.ArrayLike) -> None: ...
    def done(self) -> bool: ...
    def finished(self) -> int: ...
    def result(self) -> dict[str, Any]: ...

def trained_sets(manifest: str) -> list[str]: ...
def plot_cross_eval(
    rows: list[tuple[str, str, float, float, float, bool]],
    ceilings: list[tuple[str, float]],
    causal: list[tuple[str, float]],
    title: str,
    path: _Path,
) -> None: ...
def shipped_report(name: str) -> str: ...

class AgentWorld:
    """One world whose every agent the caller may drive."""

    def __init__(self, seed: int = 0, config: dict[str, Any] | None = None) -> None: ...
    def buffers(self) -> dict[str, np.ndarray]:
        """``ego_obs`` [64], ``social_obs`` [12*95], and per slot [13]:
        ``present``, ``external``, ``spawned``, ``active``, ``done``,
        ``event`` (i8), ``reward``, ``beta``."""
    def reset(self, seed: int) -> None: ...
    def step(self, ego_action: int, social_actions: npt.ArrayLike) -> bool: ...
    @property
    def outcome(self) -> int: ...
    @property
    def step_count(self) -> int: ...
    def state_hash(self) -> int: ...

class ObsPolicy:
    """A checkpoint acting on batches of observation rows."""

    def __init__(self, name: str, checkpoints: _Path | None = None) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def kind(self) -> str: ...
    @property
    def hidden_size(self) -> int: ...
    @property
    def needs_latents(self) -> bool: ...
    def step(
        self,
        rows: npt.NDArray[np.float32],
        state: npt.NDArray[np.float32],
        latents: npt.NDArray[np.float32] | None = None,
        beta: npt.NDArray[np.float32] | None = None,
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float32], npt.NDArray[np.float32]]: ...

def evaluate(
    ego: str,
    social: str = "idm",
    episodes: int = 500,
    seed: int = ...,
    con_prob: float = 0.75,
    checkpoints: _Path | None = None,
) -> dict[str, Any]: ...
def derive_seed(base: int, index: int) -> int: ...
def episode_seed(s: int, k: int) -> int: ...
def trajectory_hash(seed: int) -> int: ...
def shipped_checkpoints() -> list[str]: ...
def manifest(name: str) -> str: ...
def export_checkpoint(name: str, dir: _Path) -> None: ...
def run(argv: list[str]) -> str | None:
    """Runs ``tjunction-policies ARGV...`` in-process; returns help or version text when asked."""

MALLOC_TUNABLES: Final[str]

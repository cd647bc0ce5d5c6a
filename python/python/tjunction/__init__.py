"""tjunction: the uncontrolled T-intersection of Lee et al. (ITSC 2023) and
Liu et al. (ICRA 2022), with learned social drivers whose aggressiveness is
a dial β, as Gymnasium and PettingZoo environments stepped in Rust.

- :class:`TJunctionEnv` (``gymnasium.make("tjunction/TJunction-v0")``): one ego;
- :class:`TJunctionVectorEnv` (``gymnasium.make_vec(..., num_envs=N)``): N worlds in one call;
- :func:`parallel_env`: every car an agent (PettingZoo ``ParallelEnv``);
- :func:`load_policy`, :func:`evaluate`: the shipped drivers and the evaluator;
- :func:`benchmark`: any driver through the paper's evaluation, beside the shipped egos;
- :func:`run`, :func:`train`, :func:`cross_eval`: ``tjunction-policies`` in-process;
  :mod:`tjunction.sweep`: multi-seed sweeps on Ray.
"""

import os as _os

# The networks run on candle, whose CPU ops would otherwise start a thread
# pool per process sized to the machine; the environments batch their own
# work, so one intra-op thread is the fast layout (the book, *Performance*). A value
# the user set is kept.
_os.environ.setdefault("RAYON_NUM_THREADS", "1")

import gymnasium as _gym  # noqa: E402

from . import _core  # noqa: E402
from ._core import derive_seed, shipped_checkpoints  # noqa: E402
from .benchmark import BenchmarkResult, benchmark  # noqa: E402
from .env import TJunctionEnv  # noqa: E402
from .parallel import TJunctionParallelEnv, parallel_env  # noqa: E402
from .policy import Policy, evaluate, load_policy  # noqa: E402
from .vector import TJunctionVectorEnv  # noqa: E402

__version__ = _core.__version__


def run(argv) -> None:
    """Runs ``tjunction-policies ARGV...`` in this process, with the GIL
    released: the same subcommands, flags, checkpoints and manifests as the
    binary (``run(["train-ego", "--help"])`` prints its help). A bad flag or
    a failed run raises ``ValueError`` with the binary's message."""
    text = _core.run([str(a) for a in argv])
    if text:
        print(text, end="" if text.endswith("\n") else "\n")


def _with_default(argv: list, flag: str, value) -> list:
    if any(a == flag or str(a).startswith(flag + "=") for a in argv):
        return argv
    return [*argv, flag, str(value)]


def train(argv, threads: int = 1) -> None:
    """A training subcommand (``train-ego``, ``train-social-meta``, ...,
    ``pipeline``) in-process, on ``threads`` threads unless its flags say
    otherwise (``train-ego``'s ``--update-threads``/``--rollout-threads``)."""
    argv = [str(a) for a in argv]
    if not argv or not (argv[0].startswith("train-") or argv[0] == "pipeline"):
        raise ValueError(f"train() runs a training subcommand (train-ego, train-social-..., pipeline), got {argv[:1]}")
    if argv[0] == "train-ego":
        argv = _with_default(_with_default(argv, "--update-threads", threads), "--rollout-threads", threads)
    run(argv)


def cross_eval(argv=(), threads: int = 1) -> None:
    """``tjunction-policies cross-eval ARGV...`` in-process, ``threads``
    cells at a time unless ``--jobs`` is given."""
    run(_with_default(["cross-eval", *[str(a) for a in argv]], "--jobs", threads))

#: The social sets an environment accepts.
SOCIAL_SETS = list(_core.SOCIAL_SETS)

ENV_ID = "tjunction/TJunction-v0"
if ENV_ID not in _gym.registry:
    _gym.register(
        id=ENV_ID,
        entry_point="tjunction.env:TJunctionEnv",
        vector_entry_point="tjunction.vector:TJunctionVectorEnv",
    )

__all__ = [
    "BenchmarkResult",
    "ENV_ID",
    "SOCIAL_SETS",
    "Policy",
    "TJunctionEnv",
    "TJunctionParallelEnv",
    "TJunctionVectorEnv",
    "benchmark",
    "cross_eval",
    "derive_seed",
    "evaluate",
    "load_policy",
    "parallel_env",
    "run",
    "shipped_checkpoints",
    "train",
]

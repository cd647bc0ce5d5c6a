"""tjunction: the uncontrolled T-intersection of Lee et al. (ITSC 2023) and
Liu et al. (ICRA 2022), with learned social drivers whose aggressiveness is
a dial β, as Gymnasium and PettingZoo environments stepped in Rust.

- :class:`TJunctionEnv` (``gymnasium.make("tjunction/TJunction-v0")``): one ego;
- :class:`TJunctionVectorEnv` (``gymnasium.make_vec(..., num_envs=N)``): N worlds in one call;
- :func:`parallel_env`: every car an agent (PettingZoo ``ParallelEnv``);
- :func:`load_policy`, :func:`evaluate`: the shipped drivers and the evaluator.
"""

import os as _os

# The networks run on candle, whose CPU ops would otherwise start a thread
# pool per process sized to the machine; the environments batch their own
# work, so one intra-op thread is the fast layout (see the README). A value
# the user set is kept.
_os.environ.setdefault("RAYON_NUM_THREADS", "1")

import gymnasium as _gym  # noqa: E402

from . import _core  # noqa: E402
from ._core import derive_seed, shipped_checkpoints  # noqa: E402
from .env import TJunctionEnv  # noqa: E402
from .parallel import TJunctionParallelEnv, parallel_env  # noqa: E402
from .policy import Policy, evaluate, load_policy  # noqa: E402
from .vector import TJunctionVectorEnv  # noqa: E402

__version__ = _core.__version__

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
    "ENV_ID",
    "SOCIAL_SETS",
    "Policy",
    "TJunctionEnv",
    "TJunctionParallelEnv",
    "TJunctionVectorEnv",
    "derive_seed",
    "evaluate",
    "load_policy",
    "parallel_env",
    "shipped_checkpoints",
]

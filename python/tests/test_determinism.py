"""Same seed, same episode, from Python: the pinned trajectory hash of
``core/tests/determinism.rs`` reproduced by stepping the world from Python
with the same action stream (the generator re-implemented here)."""

import numpy as np

import tjunction
from tjunction import _core

M64 = (1 << 64) - 1
PINNED_TRAJECTORY_HASH_SEED_42 = 0x5A3B_4846_58C3_74A3


def splitmix64(state):
    state = (state + 0x9E37_79B9_7F4A_7C15) & M64
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58_476D_1CE4_E5B9) & M64
    z = ((z ^ (z >> 27)) * 0x94D0_49BB_1331_11EB) & M64
    return state, z ^ (z >> 31)


def rotl(x, k):
    return ((x << k) | (x >> (64 - k))) & M64


class Xoshiro:
    """core/src/rng.rs's generator: xoshiro256** seeded through SplitMix64."""

    def __init__(self, seed):
        self.s = []
        st = seed
        for _ in range(4):
            st, v = splitmix64(st)
            self.s.append(v)

    def next_u64(self):
        s = self.s
        result = (rotl((s[1] * 5) & M64, 7) * 9) & M64
        t = (s[1] << 17) & M64
        s[2] ^= s[0]
        s[3] ^= s[1]
        s[1] ^= s[2]
        s[0] ^= s[3]
        s[2] ^= t
        s[3] = rotl(s[3], 45)
        return result

    def below(self, n):
        zone = M64 - (M64 % n)
        while True:
            v = self.next_u64()
            if v < zone:
                return v % n


def python_trajectory_hash(seed):
    world = _core.AgentWorld(
        seed, {"learned_prob": 0.5, "beta": [-1.0, 0.0, 1.0, 2.0, 3.0], "idm_noise": 0.1}
    )
    actions = Xoshiro(seed ^ 0xDEAD_BEEF)
    h = world.state_hash()
    while True:
        ego = actions.below(3)
        social = np.array([actions.below(3) for _ in range(12)], dtype=np.int64)
        done = world.step(ego, social)
        h = rotl(h, 5) ^ world.state_hash()
        if done:
            return h ^ world.step_count


def test_pinned_trajectory_hash_from_python():
    assert python_trajectory_hash(42) == PINNED_TRAJECTORY_HASH_SEED_42
    for seed in (0, 7, 12345):
        assert python_trajectory_hash(seed) == _core.trajectory_hash(seed)


def test_derive_seed_matches_rust_definition():
    base, index = 0x5EED, 3
    s = base ^ ((index * 0xD1B5_4A32_D192_ED03) & M64)
    _, expected = splitmix64(s)
    assert tjunction.derive_seed(base, index) == expected


def _rollout(env, seed, steps=300):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(1)
    trace = [obs["nodes"].copy()]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(int(rng.integers(3)))
        trace.append(obs["nodes"].copy())
        if term or trunc:
            obs, _ = env.reset()
    return np.stack(trace)


def test_single_env_same_seed_same_episode():
    for social in ("idm", "meta"):
        a = _rollout(tjunction.TJunctionEnv(social=social), 11)
        b = _rollout(tjunction.TJunctionEnv(social=social), 11)
        c = _rollout(tjunction.TJunctionEnv(social=social), 12)
        assert np.array_equal(a, b)
        assert not np.array_equal(a, c)

"""Bad input fuzzed at the Python boundary (hypothesis, a fixed seed): every
call either works or raises a Python exception with a message, never
crashes or hangs, and the environment stays usable after a refused call."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

import tjunction

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
# A Rust panic reaches Python as a BaseException, not an Exception: it fails these tests.
REFUSED = Exception

# Actions of every kind a caller might pass: in range, out of range, floats,
# NaN and infinities, booleans, strings, None, arrays of odd shapes and dtypes.
weird_scalars = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(max_size=3),
    st.none(),
)
weird_actions = st.one_of(
    weird_scalars,
    st.lists(weird_scalars, max_size=4),
    st.builds(lambda n, d: np.zeros(n, dtype=d), st.integers(0, 4), st.sampled_from([np.int8, np.int64, np.float32, np.uint8, bool])),
)


def _valid_action(a) -> bool:
    if isinstance(a, (bool, np.bool_)):
        return False
    if isinstance(a, (int, np.integer)):
        return 0 <= int(a) <= 2
    if isinstance(a, np.ndarray) and a.shape in ((), (1,)) and np.issubdtype(a.dtype, np.integer):
        return 0 <= int(a.reshape(-1)[0]) <= 2
    return False


@seed(37)
@FUZZ
@given(action=weird_actions)
def test_env_step_takes_or_refuses_any_action(action):
    env = tjunction.TJunctionEnv()
    env.reset(seed=1)
    try:
        obs, r, term, trunc, info = env.step(action)
    except REFUSED as e:
        assert str(e), "an exception without a message"
        assert not _valid_action(action), f"{action!r} refused: {e}"
    else:
        assert math.isfinite(r) and all(np.isfinite(v).all() for v in obs.values())
    # Usable after a refused call.
    env.step(1)


@seed(37)
@FUZZ
@given(actions=weird_actions, n=st.integers(1, 3))
def test_vector_env_takes_or_refuses_any_action_batch(actions, n):
    env = tjunction.TJunctionVectorEnv(num_envs=n)
    env.reset(seed=2)
    try:
        env.step(actions)
    except REFUSED as e:
        assert str(e)
    env.step(np.ones(n, dtype=np.int64))


beta_values = st.one_of(
    st.none(),
    st.floats(allow_nan=True, allow_infinity=True),
    st.tuples(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True, allow_infinity=True)),
    st.text(max_size=4),
)


@seed(37)
@FUZZ
@given(
    social=st.sampled_from(["idm", "meta", "a2c_u-1_3", "nope", ""]),
    con_prob=st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)),
    beta=beta_values,
    reward=st.sampled_from([None, "paper", "liu2022", "fast", ""]),
    reset_seed=st.one_of(st.none(), st.integers(min_value=-(2**70), max_value=2**70)),
)
def test_any_scenario_is_refused_with_a_message_or_simulated_without_nan(social, con_prob, beta, reward, reset_seed):
    try:
        env = tjunction.TJunctionEnv(social=social, con_prob=con_prob, beta=beta, reward=reward)
    except REFUSED as e:
        assert str(e)
        return
    try:
        obs, _ = env.reset(seed=reset_seed)
    except REFUSED as e:
        assert str(e) and reset_seed is not None, e
        obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, r, term, trunc, _ = env.step(2)
        assert math.isfinite(r) and all(np.isfinite(v).all() for v in obs.values())
        if term or trunc:
            break


@seed(37)
@FUZZ
@given(
    shape=st.sampled_from(["right", "short", "long", "nan", "inf", "int", "missing"]),
    n=st.integers(1, 3),
)
def test_a_policy_refuses_odd_observations_with_a_message(shape, n):
    pol = tjunction.load_policy("ego_liu2022")
    env = tjunction.TJunctionVectorEnv(num_envs=n, latents="ego_liu2022")
    obs, _ = env.reset(seed=3)
    obs = {k: np.array(v) for k, v in obs.items()}
    if shape == "short":
        obs["nodes"] = obs["nodes"][:, :-1]
    elif shape == "long":
        obs["self"] = np.concatenate([obs["self"], obs["self"]], axis=1)
    elif shape == "nan":
        obs["self"][0, 0] = np.nan
    elif shape == "inf":
        obs["nodes"][0, 0, 0] = np.inf
    elif shape == "int":
        obs["mask"] = obs["mask"].astype(np.int64)
    elif shape == "missing":
        del obs["mask"]
    try:
        a = pol.act(obs)
    except REFUSED as e:
        assert str(e)
        assert shape != "right"
    else:
        assert np.asarray(a).shape == (n,) and set(np.asarray(a).tolist()) <= {0, 1, 2}


def test_close_twice_and_calls_out_of_order():
    env = tjunction.TJunctionEnv()
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(0)
    env.reset(seed=0)
    env.close()
    env.close()
    par = tjunction.parallel_env()
    par.reset(seed=0)
    par.close()
    par.close()


config_values = st.one_of(
    st.integers(min_value=-(2**40), max_value=2**40),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(max_size=5),
    st.none(),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=3),
    st.tuples(st.floats(-20, 20), st.floats(-20, 20)),
    st.just({"uniform": [-1.0, 3.0]}),
)


@seed(37)
@FUZZ
@given(key=st.sampled_from(list(tjunction._core.SCENARIO_KEYS)), value=config_values, social=st.sampled_from(["idm", "meta"]))
def test_every_scenario_field_is_refused_naming_it_or_simulated_without_nan(key, value, social):
    # Through the vector env's config dict, one field at a time.
    try:
        env = tjunction._core.VecEnv(2, 0, social, {key: value})
    except Exception as e:
        msg = str(e)
        assert msg, "an exception without a message"
        # The field is named (β through its own wording).
        assert key in msg or (key == "beta" and ("β" in msg or "beta" in msg)), f"{key}={value!r}: {msg}"
        return
    b = env.buffers()
    env.reset([1, 2])
    for _ in range(30):
        env.step(np.full(2, 2, dtype=np.int64))
        assert np.isfinite(b["obs"]).all() and np.isfinite(b["reward"]).all(), f"{key}={value!r}"

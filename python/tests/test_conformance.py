"""Every case of the world's conformance fixtures, replayed through the Python API: the sensing of the
given state, one joint step, its rewards and outcomes, and the sensing after it (fixtures README)."""

import json

import numpy as np
import pytest

from conftest import FIXTURES
from s2es import mnt

CASES = json.loads(FIXTURES.read_text())["cases"]


def test_fixture_file_is_the_one_the_rust_test_counts():
    assert len(CASES) == 45, "the fixture file changed; update this count knowingly"


def env_for(case):
    return mnt.parallel_env(
        agents=len(case["tanks"]),
        bombs=len(case["mines"]),
        size=case["size"],
        max_steps=case["max_steps"],
        reward=case["reward"],
        crashed_visible=case["crashed_visible"],
        gamma=case["gamma"],
    )


def check_sensing(env, obs, infos, want_obs, want_valid, want_headings):
    active = [f"tank_{i}" for i, o in enumerate(want_obs) if o is not None]
    assert env.agents == active
    tanks = env.layout()["tanks"]
    for i, o in enumerate(want_obs):
        if o is None:
            continue
        agent = f"tank_{i}"
        assert obs[agent].dtype == np.float32 and obs[agent].shape == (18,)
        # f32 observations against f64 fixtures: relative tolerance 1e-6 (fixtures README).
        np.testing.assert_allclose(obs[agent], o, rtol=1e-6, atol=0, err_msg=agent)
        mask = infos[agent]["action_mask"]
        assert mask.dtype == np.int8
        assert list(np.flatnonzero(mask)) == want_valid[i], agent
        assert tanks[i]["heading"] == want_headings[i], agent


@pytest.mark.parametrize("case", CASES, ids=[c["name"] for c in CASES])
def test_case(case):
    env = env_for(case)
    obs, infos = env.reset(seed=0, options={"layout": case})
    e = case["expect"]
    check_sensing(env, obs, infos, e["observations"], e["valid_actions"], e["headings_after_sensing"])

    step = case["step"]
    actions = {f"tank_{i}": a for i, a in enumerate(step["actions"]) if a is not None}
    acting = list(env.agents)
    obs, rewards, terms, truncs, infos = env.step(actions)
    want = step["expect"]
    assert set(obs) == set(rewards) == set(terms) == set(truncs) == set(infos) == set(acting)
    for i, outcome in enumerate(want["outcomes"]):
        agent = f"tank_{i}"
        if want["rewards"][i] is None:
            assert agent not in rewards
            continue
        # Rewards are f64 expressions evaluated as the README says: exact.
        assert rewards[agent] == want["rewards"][i], agent
        assert terms[agent] == (outcome != "none"), agent
        assert truncs[agent] is False, "the fixture step never times out"
        assert infos[agent].get("end", "none") == outcome, agent
    tanks = env.layout()["tanks"]
    for i, t in enumerate(tanks):
        assert [t["x"], t["y"]] == want["positions"][i], f"tank_{i}"
        # The state after `step` is sensed: a tank still active carries the heading sensing gave it.
        after = want["headings_after_sensing"][i]
        assert t["heading"] == (after if after is not None else want["headings"][i]), f"tank_{i}"
    still = {f"tank_{i}: {o}" for i, o in enumerate(want["observations_after"]) if o is not None}
    check_sensing(
        env,
        {a: obs[a] for a in env.agents},
        {a: infos[a] for a in env.agents},
        want["observations_after"],
        want["valid_actions_after"],
        want["headings_after_sensing"],
    )
    assert len(env.agents) == len(still)

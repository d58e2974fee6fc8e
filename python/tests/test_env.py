"""The PettingZoo surface of the minefield: API and seed tests, spaces, masks, episode ends, rendering
and the errors a caller can make."""

import json
import re
import subprocess

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test, seed_test
from pettingzoo.utils.conversions import parallel_to_aec

from s2es import mnt


def valid_random(env, infos, rng):
    return {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in env.agents}


def play(env, seed, rng):
    """One episode of random valid actions: every step's dicts, in order."""
    obs, infos = env.reset(seed=seed)
    steps = [(obs, infos)]
    while env.agents:
        out = env.step(valid_random(env, infos, rng))
        obs, infos = out[0], out[4]
        steps.append(out)
    return steps


@pytest.mark.parametrize("kwargs", [{}, {"agents": 15, "bombs": 3}, {"agents": 5, "size": 25, "bombs": 10, "reward": "immediate"}])
def test_parallel_api(kwargs):
    parallel_api_test(mnt.parallel_env(**kwargs), num_cycles=1000)


def test_parallel_seed_test():
    # PettingZoo's parallel seed test samples actions without the mask; masked-out actions raise, so
    # the test runs on the seeds it fixes (reset 42, action spaces 42 + i), whose play stays valid.
    parallel_seed_test(mnt.parallel_env)


def test_aec_seed_test():
    # The AEC seed test samples with the info masks, so every action is valid whatever the seeds.
    seed_test(lambda: parallel_to_aec(mnt.parallel_env()), num_cycles=500)
    seed_test(lambda: parallel_to_aec(mnt.parallel_env(agents=10, bombs=5)), num_cycles=500)


def test_spaces_and_dtypes():
    env = mnt.parallel_env()
    assert env.possible_agents == ["tank_0", "tank_1", "tank_2"]
    for a in env.possible_agents:
        space = env.observation_space(a)
        assert space.shape == (18,) and space.dtype == np.float32
        assert env.action_space(a).n == 5
        assert env.observation_space(a) is space
    obs, infos = env.reset(seed=1)
    for a in env.agents:
        assert obs[a] in env.observation_space(a)
        assert infos[a]["action_mask"].dtype == np.int8 and infos[a]["action_mask"].shape == (5,)


def test_random_valid_play_ends_every_tank_once():
    env = mnt.parallel_env(agents=4, bombs=6)
    rng = np.random.default_rng(0)
    kinds = set()
    for episode in range(200):
        steps = play(env, 1000 + episode, rng)
        ended = {}
        for n, (obs, rew, term, trunc, infos) in enumerate(steps[1:], start=1):
            for a in obs:
                assert a not in ended, f"{a} acted after it ended"
                assert obs[a] in env.observation_space(a)
                assert not (term[a] and trunc[a])
                if term[a] or trunc[a]:
                    ended[a] = infos[a]["end"]
                    assert (infos[a]["end"] == "timeout") == trunc[a]
                    assert rew[a] == (1.0 if infos[a]["end"] == "success" else 0.0)
                else:
                    assert "end" not in infos[a] and rew[a] == 0.0
                    assert infos[a]["action_mask"].any(), "a live tank always has a valid action"
        assert sorted(ended) == env.possible_agents
        assert len(steps) - 1 <= env.settings["max_steps"]
        kinds |= set(ended.values())
    assert kinds == {"success", "mine", "collision", "timeout"}


def test_timeout_gives_o_prime_and_cuts_at_max_steps():
    env = mnt.parallel_env(agents=1, bombs=0, size=16, max_steps=1)
    # A tank far from the target times out after its one step, with its next observation and mask.
    layout = {"tanks": [{"x": 0, "y": 8, "heading": 2, "status": "active"}], "target": [15, 8], "mines": []}
    env.reset(options={"layout": layout})
    obs, rew, term, trunc, infos = env.step({"tank_0": 2})
    assert trunc == {"tank_0": True} and term == {"tank_0": False} and rew == {"tank_0": 0.0}
    assert infos["tank_0"]["end"] == "timeout" and env.agents == []
    assert obs["tank_0"][10] == 1.0, "o' still points at the target in front"
    assert list(infos["tank_0"]["action_mask"]) == [1, 1, 1, 1, 1]


def test_seeds_fix_the_layout_stream():
    a, b = mnt.parallel_env(), mnt.parallel_env()
    a.reset(seed=7)
    first = [a.layout()] + [a.reset() and a.layout() for _ in range(3)]
    b.reset(seed=7)
    assert b.layout() == first[0]
    assert [b.reset() and b.layout() for _ in range(3)] == first[1:]
    b.reset(seed=8)
    assert b.layout() != first[0]
    # A layout reset with a seed restarts the stream: the next plain reset draws its first layout.
    b.reset(seed=7, options={"layout": first[2]})
    assert b.layout()["tanks"] == first[2]["tanks"]
    b.reset()
    assert b.layout() == first[0]


def test_same_layouts_as_a_run_of_that_seed(s2es_bin, tmp_path):
    # `s2es show --run DIR --episode 0 --seed S` plays on the layout of seed S: its start grid must be
    # the grid of `reset(seed=S)`.
    run = tmp_path / "run"
    subprocess.run(
        [s2es_bin, "run", "--transport", "inproc", "--algo", "iql", "--agents", "3", "--bombs", "5",
         "--episodes", "1", "--seed", "1", "--out", run],
        check=True, capture_output=True,
    )
    env = mnt.parallel_env(render_mode="ansi")
    for seed in (1, 5, 12):
        shown = subprocess.run(
            [s2es_bin, "show", "--run", run, "--episode", "0", "--seed", str(seed)],
            check=True, capture_output=True, text=True,
        ).stdout
        env.reset(seed=seed)
        lay = env.layout()
        # Grid rows: a 3-wide row number, then 3 characters a cell; a start is `[i]`, a crash `xi`.
        rows = [line.ljust(52) for line in shown.splitlines() if line[:3].strip().isdigit()][:16]
        cell = {(x, y): r[4 + 3 * x: 7 + 3 * x] for y, r in enumerate(rows) for x in range(16)}
        assert [c for c, text in cell.items() if text[1] == "T"] == [tuple(lay["target"])], shown
        starts = {(t["x"], t["y"]) for t in lay["tanks"]}
        assert {c for c, text in cell.items() if text[0] == "["} == starts, shown
        # A mine is drawn `*` unless a tank crashed on it.
        shown_mines = {c for c, text in cell.items() if text[1] == "*"}
        mines = {tuple(m) for m in lay["mines"]}
        assert shown_mines <= mines and all("x" in cell[m] for m in mines - shown_mines), shown


def test_ansi_is_s2es_show_layout(s2es_bin, tmp_path):
    env = mnt.parallel_env(agents=5, bombs=8, render_mode="ansi")
    _, infos = env.reset(seed=3)
    rng = np.random.default_rng(3)
    for _ in range(3):
        path = tmp_path / "layout.json"
        path.write_text(json.dumps(env.layout()))
        shown = subprocess.run([s2es_bin, "show", "--layout", path], check=True, capture_output=True, text=True)
        assert env.render() == shown.stdout
        if not env.agents:
            break
        infos = env.step(valid_random(env, infos, rng))[4]


def test_rgb_array_picture():
    env = mnt.parallel_env(agents=2, bombs=1, size=16, render_mode="rgb_array")
    layout = {
        "tanks": [{"x": 1, "y": 1, "heading": 2, "status": "active"}, {"x": 5, "y": 5, "heading": 0, "status": "crashed"}],
        "target": [10, 3],
        "mines": [[5, 5]],
    }
    env.reset(options={"layout": layout})
    img = env.render()
    assert isinstance(img, np.ndarray) and img.dtype == np.uint8 and img.shape == (512, 512, 3)
    cell = 32
    at = lambda x, y, dx=0.5, dy=0.5: tuple(img[int((y + dy) * cell), int((x + dx) * cell)])  # noqa: E731
    assert at(10, 3) == (40, 160, 60), "target green"
    assert at(0, 0) == (240, 240, 230), "empty cell"
    assert at(1, 1, 0.8) == (255, 255, 255), "heading stroke points east"
    assert at(1, 1, 0.2) == (31, 119, 180), "tank 0 colour behind it"
    assert at(5, 5, 0.2, 0.2) == (220, 30, 30), "crashed tank's cross"


def test_render_without_mode_returns_none():
    env = mnt.parallel_env()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="without a render_mode"):
        assert env.render() is None


def test_refused_actions_change_nothing():
    env = mnt.parallel_env(agents=2, bombs=0)
    layout = {
        "tanks": [{"x": 0, "y": 0, "heading": 0, "status": "active"}, {"x": 8, "y": 8, "heading": 0, "status": "active"}],
        "target": [15, 15],
        "mines": [],
    }
    _, infos = env.reset(options={"layout": layout})
    before = env.layout()
    # Heading north in the top-left corner: only R (turn east) stays on the grid.
    assert list(infos["tank_0"]["action_mask"]) == [0, 0, 0, 0, 1]
    bad = [
        ({"tank_0": 2, "tank_1": 2}, ValueError, "action 2 (F) would leave the grid; valid now: R"),
        ({"tank_0": 7, "tank_1": 2}, ValueError, "not one of 0..=4"),
        ({"tank_0": -1, "tank_1": 2}, ValueError, "not one of 0..=4"),
        ({"tank_0": 2**70, "tank_1": 2}, ValueError, "not one of 0..=4"),
        ({"tank_0": 2.0, "tank_1": 2}, TypeError, "an action is an integer"),
        ({"tank_0": "F", "tank_1": 2}, TypeError, "an action is an integer"),
        ({"tank_0": True, "tank_1": 2}, TypeError, "got bool True"),
        ({"tank_0": np.bool_(False), "tank_1": 2}, TypeError, "got bool"),
        ({"tank_1": 2}, ValueError, "tank_0 is active and got no action"),
        ({"tank_0": 4, "tank_1": 2, "tank_9": 0}, ValueError, "unknown agent 'tank_9'"),
        ([3, 2], TypeError, "dict of agent -> action"),
    ]
    for actions, error, text in bad:
        with pytest.raises(error, match=re.escape(text)):
            env.step(actions)
        assert env.layout() == before
    obs, *_ = env.step({"tank_0": np.int64(4), "tank_1": np.int8(2)})
    assert set(obs) == {"tank_0", "tank_1"}


def test_actions_after_the_end_are_refused():
    env = mnt.parallel_env(agents=2, bombs=0)
    layout = {
        "tanks": [{"x": 4, "y": 5, "heading": 0, "status": "active"}, {"x": 8, "y": 8, "heading": 0, "status": "active"}],
        "target": [4, 4],
        "mines": [],
    }
    env.reset(options={"layout": layout})
    _, rew, term, _, infos = env.step({"tank_0": 2, "tank_1": 2})
    assert rew["tank_0"] == 1.0 and term["tank_0"] and infos["tank_0"]["end"] == "success"
    assert env.agents == ["tank_1"]
    with pytest.raises(ValueError, match=r"tank_0 has ended its episode \(done\)"):
        env.step({"tank_0": 2, "tank_1": 2})
    env.step({"tank_0": None, "tank_1": 2})


def test_step_before_reset_and_after_the_end():
    env = mnt.parallel_env(agents=1, bombs=0, max_steps=1)
    with pytest.raises(ValueError, match="call reset"):
        env.step({"tank_0": 2})
    _, infos = env.reset(seed=0)
    env.step({"tank_0": int(np.flatnonzero(infos["tank_0"]["action_mask"])[0])})
    assert env.agents == []
    with pytest.raises(ValueError, match="the episode is over"):
        env.step({})


@pytest.mark.parametrize(
    "kwargs, error, text",
    [
        ({"agents": 0}, ValueError, "run.agents: must be at least 1"),
        ({"agents": 257}, ValueError, "at most 256 tanks"),
        ({"agents": -2}, ValueError, "agents must be an integer in 0..4294967295, got -2"),
        ({"bombs": 2**70}, ValueError, "bombs must be an integer in 0..4294967295"),
        ({"agents": "3"}, TypeError, "agents must be an integer"),
        ({"agents": True}, TypeError, "agents must be an integer"),
        ({"agents": 3.0}, TypeError, "agents must be an integer"),
        ({"size": 1}, ValueError, "run.size: must be at least 2"),
        ({"size": 4, "agents": 10, "bombs": 6}, ValueError, "need 17 cells"),
        ({"max_steps": 0}, ValueError, "max_steps must be at least 1"),
        ({"reward": "sometimes"}, ValueError, 'reward must be "delayed" or "immediate"'),
        ({"reward": 1}, TypeError, "reward must be"),
        ({"crashed_visible": 1}, TypeError, "crashed_visible must be a bool"),
        ({"gamma": 1.5}, ValueError, "gamma"),
        ({"gamma": "0.9"}, TypeError, "gamma must be a number"),
        ({"render_mode": "human"}, ValueError, "render_mode must be"),
    ],
)
def test_bad_arguments(kwargs, error, text):
    with pytest.raises(error, match=text):
        mnt.parallel_env(**kwargs)


@pytest.mark.parametrize(
    "options, error, text",
    [
        ({"layout": "{not json"}, ValueError, "layout: not JSON"),
        ({"layout": 3}, TypeError, "layout must be a dict"),
        ({"layout": {"tanks": [], "target": [1, 1], "mines": []}}, ValueError, "0 tanks; a layout holds 1..=256"),
        (
            {"layout": {"tanks": [{"x": 0, "y": 0, "heading": 0, "status": "active"}, {"x": 3, "y": 3, "heading": 0, "status": "active"}], "target": [1, 1], "mines": []}},
            ValueError,
            "tank count 2 differs from this environment's 1",
        ),
        ({"layout": {"size": 8, "tanks": [{"x": 0, "y": 0, "heading": 0, "status": "active"}], "target": [1, 1], "mines": []}}, ValueError, "size 8 differs"),
        ({"layout": {"tanks": [{"x": 1, "y": 1, "heading": 0, "status": "active"}], "target": [1, 1], "mines": []}}, ValueError, "stands on the target"),
        ({"layout": {"tanks": [{"x": 20, "y": 1, "heading": 0, "status": "active"}], "target": [1, 1], "mines": []}}, ValueError, "off the 16x16 grid"),
    ],
)
def test_bad_layouts(options, error, text):
    env = mnt.parallel_env(agents=1, bombs=0)
    with pytest.raises(error, match=text):
        env.reset(options=options)


@pytest.mark.parametrize("seed, error", [(-1, ValueError), (2**64, ValueError), (1.5, TypeError)])
def test_bad_seeds(seed, error):
    with pytest.raises(error, match="seed"):
        mnt.parallel_env().reset(seed=seed)


def _mutations():
    """Broken variants of a valid one-tank layout: each must be refused with a ValueError."""
    tank = {"x": 3, "y": 3, "heading": 0, "status": "active"}
    base = {"tanks": [tank], "target": [8, 8], "mines": [[1, 1]]}
    yield {**base, "tanks": [{**tank, "heading": 9}]}, "headings are 0..=7"
    yield {**base, "tanks": [{**tank, "status": "flying"}]}, "unknown status"
    yield {**base, "tanks": [{**tank, "x": -1}]}, "off the 16x16 grid"
    yield {**base, "tanks": [{**tank, "y": 2**40}]}, "off the 16x16 grid"
    yield {**base, "tanks": [{**tank, "x": 1, "y": 1}]}, "stands on the mine"
    yield {**base, "tanks": [{**tank, "status": "crashed"}]}, "neither a mine nor another crashed tank"
    yield {**base, "tanks": [{**tank, "status": "done"}]}, "not on the target"
    yield {**base, "mines": [[8, 8]]}, "mine on the target"
    yield {**base, "mines": [[1, 1], [1, 1]]}, "two mines"
    yield {**base, "target": [1]}, "layout:"
    yield {**base, "tanks": [{"x": 3, "y": 3}]}, "missing field"
    yield {**base, "gamma": "high"}, "layout:"
    yield {**base, "wind": 3}, "unknown field"
    yield {**base, "elapsed_steps": 30}, "leaves no step"
    yield {**base, "size": 5000}, "size 5000 is outside"


@pytest.mark.parametrize("layout, text", list(_mutations()))
def test_broken_layouts_are_value_errors_not_panics(layout, text):
    env = mnt.parallel_env(agents=1, bombs=1)
    with pytest.raises(ValueError, match=re.escape(text)):
        env.reset(options={"layout": layout})

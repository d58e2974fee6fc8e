"""The Minefield Navigation Task as a PettingZoo ``ParallelEnv``, stepped by the project's Rust world.

The dynamics are ``s2es_world::minefield`` (the crate the conformance fixtures check), called once per
step through ``s2es._native``; this module only turns its arrays into PettingZoo's per-agent dicts.
"""

from __future__ import annotations

import json
import numbers
import operator
import os
from collections.abc import Mapping

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from s2es import _native

#: Action names by index (docs/model.md §3): turn by ``a - 2`` steps of 45°, then move one cell.
ACTION_NAMES = ("L", "LF", "F", "RF", "R")
#: End kinds by the native end code.
END_NAMES = tuple(_native.END_NAMES)
_TIMEOUT = END_NAMES.index("timeout")
_SETTINGS = ("size", "max_steps", "crashed_visible", "reward", "gamma")


def parallel_env(
    agents=3,
    bombs=5,
    size=16,
    max_steps=None,
    reward="delayed",
    crashed_visible=True,
    render_mode=None,
    gamma=0.9,
):
    """A minefield of ``size`` x ``size`` cells with ``agents`` tanks and ``bombs`` mines.

    ``max_steps=None`` is the spec default (30, or 50 on grids of side >= 25); ``reward`` is
    ``"delayed"`` or ``"immediate"``; ``gamma`` only scales the immediate reward (docs/model.md §4).
    """
    return MinefieldEnv(agents, bombs, size, max_steps, reward, crashed_visible, render_mode, gamma)


def _int(name, v, limit=2**32):
    """``v`` as an int in ``0..limit`` (the native type's range, so no OverflowError reaches the caller)."""
    # bool is an int in Python, but `agents=True` is a mistake, not one tank.
    if isinstance(v, bool) or not isinstance(v, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(v).__name__} {v!r}")
    if not 0 <= v < limit:
        raise ValueError(f"{name} must be an integer in 0..{limit - 1}, got {v}")
    return int(v)


class MinefieldEnv(ParallelEnv):
    """Tanks ``tank_0`` … ``tank_{n-1}`` cross a minefield to a target (docs/model.md §1–4).

    Observations are float32 ``Box(0, 1, (18,))``: 5 mine sonars, 5 tank sonars, the one-hot relative
    target bearing. Actions are ``Discrete(5)`` (L, LF, F, RF, R); moves off the grid are invalid and
    ``infos[agent]["action_mask"]`` (int8, 1 = valid) says which. A tank leaves ``agents`` when it
    reaches the target, hits a mine, collides (terminated) or times out (truncated); its last info
    says how in ``"end"``.
    """

    metadata = {"name": "s2es_mnt_v0", "render_modes": ["ansi", "rgb_array"], "render_fps": 4, "is_parallelizable": True}

    def __init__(
        self,
        agents=3,
        bombs=5,
        size=16,
        max_steps=None,
        reward="delayed",
        crashed_visible=True,
        render_mode=None,
        gamma=0.9,
    ):
        if max_steps is None:
            max_steps = 0  # the native world's "spec default"
        elif _int("max_steps", max_steps) < 1:
            raise ValueError(f"max_steps must be at least 1 (or None for the spec default), got {max_steps}")
        if not isinstance(crashed_visible, (bool, np.bool_)):
            raise TypeError(f"crashed_visible must be a bool, got {type(crashed_visible).__name__} {crashed_visible!r}")
        if not isinstance(reward, str):
            raise TypeError(f'reward must be "delayed" or "immediate", got {type(reward).__name__} {reward!r}')
        if isinstance(gamma, bool) or not isinstance(gamma, numbers.Real):
            raise TypeError(f"gamma must be a number, got {type(gamma).__name__} {gamma!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None, 'ansi' or 'rgb_array', got {render_mode!r}")
        self._world = _native.World(
            _int("agents", agents),
            _int("bombs", bombs),
            _int("size", size),
            max_steps,
            bool(crashed_visible),
            reward,
            float(gamma),
        )
        size, n, bombs, max_steps, crashed_visible, reward, gamma = self._world.settings
        #: The resolved settings (``max_steps`` filled in), as a layout file names them.
        self.settings = {
            "size": size,
            "agents": n,
            "bombs": bombs,
            "max_steps": max_steps,
            "crashed_visible": crashed_visible,
            "reward": reward,
            "gamma": gamma,
        }
        self.render_mode = render_mode
        self.possible_agents = [f"tank_{i}" for i in range(n)]
        self.agents = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        # One space object per agent, returned as it is (PettingZoo seeds each on its own).
        self.observation_spaces = {
            a: spaces.Box(0.0, 1.0, shape=(_native.OBS_LEN,), dtype=np.float32) for a in self.possible_agents
        }
        self.action_spaces = {a: spaces.Discrete(_native.N_ACTIONS) for a in self.possible_agents}
        self._seeded = False

    def observation_space(self, agent):
        return self.observation_spaces[agent]

    def action_space(self, agent):
        return self.action_spaces[agent]

    def reset(self, seed=None, options=None):
        """A new episode. ``seed`` restarts the layout stream: ``reset(seed=S)`` and the plain resets
        after it lay out the episodes of ``s2es run --seed S`` in order. ``options={"layout": L}``
        starts from a layout instead (a dict, or JSON text, in the shape ``s2es show --layout`` reads;
        settings it leaves out are this environment's, settings it states must match them)."""
        if seed is not None:
            seed = _int("seed", seed, 2**64)
        elif not self._seeded:
            seed = int.from_bytes(os.urandom(8), "little")
        if seed is not None:
            self._seeded = True
        layout = options.get("layout") if isinstance(options, Mapping) else None
        if layout is None:
            (obs, mask), active = self._world.reset(seed)
        else:
            (obs, mask), active = self._world.load_layout(self._layout_text(layout), seed)
        self.agents = [a for a, on in zip(self.possible_agents, active) if on]
        index = self._index
        return (
            {a: obs[index[a]] for a in self.agents},
            {a: {"action_mask": mask[index[a]]} for a in self.agents},
        )

    def _layout_text(self, layout):
        if isinstance(layout, (str, bytes)):
            try:
                layout = json.loads(layout)
            except ValueError as e:
                raise ValueError(f"layout: not JSON: {e}") from None
        if not isinstance(layout, Mapping):
            raise TypeError(f"layout must be a dict or JSON text, got {type(layout).__name__}")
        full = dict(layout)
        for key in _SETTINGS:
            full.setdefault(key, self.settings[key])
        return json.dumps(full)

    def step(self, actions):
        """One joint step: every active tank moves at once (docs/model.md §3). ``actions`` maps each agent in
        ``agents`` to its action; a masked-out action, a missing one or one for an agent that has
        ended raises ``ValueError`` and leaves the episode as it was."""
        if not isinstance(actions, Mapping):
            raise TypeError(f"actions must be a dict of agent -> action, got {type(actions).__name__}")
        slots = [-1] * len(self.possible_agents)
        for agent, a in actions.items():
            i = self._index.get(agent)
            if i is None:
                raise ValueError(f"unknown agent {agent!r}; the agents are tank_0 .. tank_{len(slots) - 1}")
            if a is None:
                continue
            if isinstance(a, (bool, np.bool_)):
                raise TypeError(f"{agent}: an action is an integer 0..4, got bool {a!r}")
            try:
                a = operator.index(a)
            except TypeError:
                raise TypeError(f"{agent}: an action is an integer 0..4, got {type(a).__name__} {a!r}") from None
            if not 0 <= a < _native.N_ACTIONS:
                raise ValueError(f"{agent}: action {a} is not one of 0..=4 (L LF F RF R)")
            slots[i] = a
        (obs, mask), rewards, ends = self._world.step(slots)
        index = self._index
        observations, rew, terminations, truncations, infos = {}, {}, {}, {}, {}
        still = []
        for agent in self.agents:
            i = index[agent]
            end = ends[i]
            rew[agent] = rewards[i]
            terminations[agent] = 0 < end < _TIMEOUT
            truncations[agent] = end == _TIMEOUT
            if end:
                # A tank that reached the target or crashed is not sensed: zeros (a timed-out tank
                # has its o′).
                o = obs[i] if obs[i] is not None else np.zeros(_native.OBS_LEN, np.float32)
                m = mask[i] if mask[i] is not None else np.zeros(_native.N_ACTIONS, np.int8)
                observations[agent] = o
                infos[agent] = {"action_mask": m, "end": END_NAMES[end]}
            else:
                observations[agent] = obs[i]
                infos[agent] = {"action_mask": mask[i]}
                still.append(agent)
        self.agents = still
        return observations, rew, terminations, truncations, infos

    def layout(self):
        """The current state as a layout dict (what ``s2es show --layout FILE`` reads)."""
        return json.loads(self._world.layout())

    def render(self):
        """``ansi``: the text of ``s2es show --layout`` for the state; ``rgb_array``: a uint8
        ``(H, W, 3)`` picture of the grid."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode: pass render_mode='ansi' or 'rgb_array'")
            return None
        if self.render_mode == "ansi":
            return self._world.render_ansi()
        return self._world.render_rgb(max(4, min(32, 512 // self.settings["size"])))

    def close(self):
        pass

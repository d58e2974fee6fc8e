"""Steps per second of random valid play through the Python API (3 and 15 tanks on 16x16), beside the
Rust world's own step time from `cargo bench -p s2es-world`, so the cost of the binding is visible.

    python python/bench.py              # also runs `cargo bench -p s2es-world` (needs cargo)
    python python/bench.py --no-cargo   # the Python side only

Two Python loops per scenario: `native`, one `s2es._native.World.step` call per joint step with the
actions chosen from its masks; `ParallelEnv`, the PettingZoo dicts of `s2es.mnt`. Both include
the episode resets and the random choice of each tank's valid action; the Rust figure is step+sense
alone. Each figure is the best of several repetitions (the machine may be shared).
"""

import argparse
import random
import re
import subprocess
import time
from pathlib import Path

from s2es import _native, mnt

SCENARIOS = [("16x16, 3 tanks, 5 mines", 3, 5), ("16x16, 15 tanks, 3 mines", 15, 3)]
# The valid actions of a mask, keyed by its bytes: one dict look-up per tank.
VALID = {bytes(bits >> a & 1 for a in range(5)): [a for a in range(5) if bits >> a & 1] for bits in range(32)}


def native_play(agents, bombs, steps, seed):
    world = _native.World(agents, bombs, 16, 0, True, "delayed", 0.9)
    rng = random.Random(seed)
    (_, masks), _ = world.reset(seed)
    t = time.perf_counter()
    for _ in range(steps):
        actions = [-1 if m is None else rng.choice(VALID[m.tobytes()]) for m in masks]
        (_, masks), _, ends = world.step(actions)
        if 0 not in ends:  # no tank is still active
            (_, masks), _ = world.reset()
    return (time.perf_counter() - t) / steps


def env_play(agents, bombs, steps, seed):
    env = mnt.parallel_env(agents=agents, bombs=bombs)
    rng = random.Random(seed)
    _, infos = env.reset(seed=seed)
    t = time.perf_counter()
    for _ in range(steps):
        actions = {a: rng.choice(VALID[infos[a]["action_mask"].tobytes()]) for a in env.agents}
        infos = env.step(actions)[4]
        if not env.agents:
            _, infos = env.reset()
    return (time.perf_counter() - t) / steps


def best(fn, *args, repeats=5):
    return min(fn(*args) for _ in range(repeats))


def rust_step_ns(repo):
    """{scenario: step+sense ns} from the world crate's own benchmark."""
    out = subprocess.run(
        ["cargo", "bench", "--quiet", "-p", "s2es-world", "--bench", "world_step"],
        cwd=repo, check=True, capture_output=True, text=True,
    ).stdout
    found = re.findall(r"^(.+?)\s+reset\+sense\s+\d+ ns\s+step\+sense\s+(\d+) ns", out, re.M)
    return {name.strip(): float(ns) for name, ns in found}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=50_000, help="joint steps per repetition")
    p.add_argument("--no-cargo", action="store_true", help="skip `cargo bench -p s2es-world`")
    args = p.parse_args()
    rust = {} if args.no_cargo else rust_step_ns(Path(__file__).resolve().parents[1])
    print(f"{'scenario':<26} {'Rust step':>10} {'native':>22} {'ParallelEnv':>22} {'above Rust':>11}")
    for name, agents, bombs in SCENARIOS:
        nat = best(native_play, agents, bombs, args.steps, 1)
        env = best(env_play, agents, bombs, args.steps, 1)
        r = rust.get(name)
        rust_col = f"{r / 1e3:8.2f} µs" if r else f"{'n/a':>11}"
        above = f"{env * 1e6 - r / 1e3:8.2f} µs" if r else f"{'n/a':>11}"
        print(
            f"{name:<26} {rust_col:>10} {1 / nat:>9.0f}/s {nat * 1e6:6.2f} µs {1 / env:>9.0f}/s {env * 1e6:6.2f} µs {above:>11}"
        )
    print("native and ParallelEnv: joint steps per second and µs per step of random valid play, resets included;")
    print("above Rust: ParallelEnv µs per step minus the Rust world's step+sense (cargo bench -p s2es-world)")


if __name__ == "__main__":
    main()

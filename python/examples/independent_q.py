"""Independent tabular Q-learning on the minefield: one Q table per tank, nothing shared (the
paper's IQL baseline, with a table instead of its 18-36-5 network).

A tank's state is coarse: the relative target bearing (8 values) and which of the ten sonars read
1, i.e. a mine, a tank or the edge right next to it in that direction (10 bits). ε-greedy over the
valid actions, one Q-learning update per step; a timeout counts as terminal, as in the original MNT.

    python python/examples/independent_q.py --episodes 5000
"""

import argparse

import numpy as np

from s2es import mnt

BITS = 1 << np.arange(10)


def state(obs):
    """One integer per observation: bearing index, then the ten 'obstacle next to me' bits."""
    return int(obs[10:].argmax()) | int(BITS @ (obs[:10] >= 1.0)) << 3


def greedy(q, mask, rng):
    """The best valid action, ties broken at random."""
    values = np.where(mask == 1, q, -np.inf)
    return int(rng.choice(np.flatnonzero(values == values.max())))


def train(episodes=5000, agents=3, bombs=5, seed=0, alpha=0.2, gamma=0.9, eps=(0.5, 0.02)):
    """Returns each episode's success rate (tanks that reached the target / tanks)."""
    env = mnt.parallel_env(agents=agents, bombs=bombs)
    rng = np.random.default_rng(seed)
    q = np.zeros((agents, 8 << 10, 5))
    rates = []
    obs, infos = env.reset(seed=seed)
    for episode in range(episodes):
        # ε falls linearly to its floor over the first 60 % of the episodes.
        epsilon = max(eps[1], eps[0] - (eps[0] - eps[1]) * episode / (0.6 * episodes))
        states = {a: state(o) for a, o in obs.items()}
        successes = 0
        while env.agents:
            actions = {}
            for a in env.agents:
                mask, i = infos[a]["action_mask"], int(a[5:])
                if rng.random() < epsilon:
                    actions[a] = int(rng.choice(np.flatnonzero(mask)))
                else:
                    actions[a] = greedy(q[i, states[a]], mask, rng)
            obs, rewards, terms, truncs, infos = env.step(actions)
            for a, u in actions.items():
                i, s = int(a[5:]), states[a]
                if terms[a] or truncs[a]:
                    target = rewards[a]
                    successes += infos[a]["end"] == "success"
                else:
                    states[a] = state(obs[a])
                    target = rewards[a] + gamma * q[i, states[a]][infos[a]["action_mask"] == 1].max()
                q[i, s, u] += alpha * (target - q[i, s, u])
        rates.append(successes / agents)
        obs, infos = env.reset()
    return rates


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=5000)
    p.add_argument("--agents", type=int, default=3)
    p.add_argument("--bombs", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    rates = train(args.episodes, args.agents, args.bombs, args.seed)
    block = 500
    for start in range(0, len(rates), block):
        print(f"episodes {start + 1:>6}-{min(start + block, len(rates)):<6} success rate {np.mean(rates[start:start + block]):.3f}")


if __name__ == "__main__":
    main()

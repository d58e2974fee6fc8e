#!/usr/bin/env python3
"""Two analyses of a sweep folder that `s2es report` does not make; standard library only. Groups are
named as the report names them (algorithm, then the keys set apart from --defaults, a config.toml of
the defaults, e.g. from `s2es run --prepare-only`).

budget: Welch's t at equal packet budget: every point of the methods given with --methods against
  the point of --baseline whose packets per episode are nearest (on a log scale, within --ratio), on
  each run's early and converged success (first and last 10 % of its episodes, as the report defines
  them); Holm's correction over all comparisons.
    python3 docs/results/analysis.py budget SWEEP_DIR --defaults D/config.toml \
        --baseline "es-aexp-sync-all when=schedule" --methods s2es-q,s2es-h
dip: rise-then-drop per group, on blocks of --block episodes: the largest fall of the mean curve over
  seeds, from a block P to a later block T; per seed the dip s[P] - s[T] and the late drop s[P] - (mean
  of the last 10 % of episodes), mean and 95 % CI over seeds. P and T are
  chosen on the same runs, so a dip of a few hundredths is what noise alone gives: compare with a
  group that has no replay.
    python3 docs/results/analysis.py dip SWEEP_DIR --defaults D/config.toml
"""
import argparse, csv, gzip, json, math, os, tomllib

def betacf(a, b, x):
    qab, qap, qam, c, d = a + b, a + 1, a - 1, 1.0, 1 - (a + b) * x / (a + 1)
    d = 1 / (d if abs(d) > 1e-300 else 1e-300); h = d
    for m in range(1, 300):
        m2 = 2 * m
        for aa in (m * (b - m) * x / ((qam + m2) * (a + m2)), -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))):
            d = 1 + aa * d; d = 1 / (d if abs(d) > 1e-300 else 1e-300)
            c = 1 + aa / c if abs(1 + aa / c) > 1e-300 else 1e-300
            h *= d * c
        if abs(d * c - 1) < 1e-14: break
    return h

def betai(a, b, x):
    if x <= 0: return 0.0
    if x >= 1: return 1.0
    bt = math.exp(math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log(1 - x))
    return bt * betacf(a, b, x) / a if x < (a + 1) / (a + b + 2) else 1 - bt * betacf(b, a, 1 - x) / b

def t_two_sided(t, df):
    return betai(df / 2, 0.5, df / (df + t * t))

def t_quantile(p, df):
    lo, hi = 0.0, 100.0
    for _ in range(200):
        mid = (lo + hi) / 2
        if 1 - t_two_sided(mid, df) / 2 < p: lo = mid
        else: hi = mid
    return (lo + hi) / 2

def mean(v): return sum(v) / len(v)
def var(v):
    m = mean(v); return sum((x - m) ** 2 for x in v) / (len(v) - 1)

def welch(a, b):
    va, vb = var(a) / len(a), var(b) / len(b)
    d, se = mean(a) - mean(b), math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    h = t_quantile(0.975, df) * se
    return d, d - h, d + h, t_two_sided(abs(d) / se, df)

DEFAULT = {}
def label(cfg, algo):
    """The report's method and setting: keys of [world, learner, transfer, etl] off their defaults."""
    choices, rest = [], []
    for sec in ("world", "learner", "transfer", "etl"):
        for k, v in sorted(cfg.get(sec, {}).items()):
            if DEFAULT.get(sec, {}).get(k) != v:
                v = str(int(v)) if isinstance(v, float) and v.is_integer() else str(v).lower() if isinstance(v, bool) else str(v)
                (choices if k in ("shared", "learned", "when") else rest).append(f"{k}={v}")
    return " ".join([algo] + choices), " ".join(rest)

def runs(root):
    for d, _, files in os.walk(root):
        if "summary.json" not in files or "config.toml" not in files: continue
        s = json.load(open(os.path.join(d, "summary.json")))
        if s.get("status") != "complete": continue
        cfg = tomllib.load(open(os.path.join(d, "config.toml"), "rb"))
        plain = os.path.join(d, "episodes.csv")  # or compressed, as a sweep writes it by default
        f = open(plain, newline="") if os.path.isfile(plain) else gzip.open(plain + ".gz", "rt", newline="")
        rows = [float(r["success_rate"]) for r in csv.DictReader(f)]
        yield label(cfg, s["algo"]), s["packets_per_episode"], rows

def window(rows):
    return max(1, math.ceil(len(rows) * 0.10))

def ci(v):
    h = t_quantile(0.975, len(v) - 1) * math.sqrt(var(v) / len(v)) if len(v) > 1 else float("nan")
    return f"{mean(v):+.3f} [{mean(v) - h:+.3f}, {mean(v) + h:+.3f}]"

def dip(a):
    groups = {}
    for key, _, rows in runs(a.dir):
        groups.setdefault(key, []).append(rows)
    print("| method | setting | runs | peak block | trough block | peak − trough | peak − converged |")
    print("|---|---|---:|---|---|---:|---:|")
    for (m, s), rs in sorted(groups.items()):
        n = min(len(r) for r in rs) // a.block
        blocks = [[mean(r[b * a.block:(b + 1) * a.block]) for b in range(n)] for r in rs]
        curve = [mean([bl[b] for bl in blocks]) for b in range(n)]
        # The largest fall of the mean curve: a block P and a later block T with curve[P] - curve[T] largest.
        p, t = max(((p, t) for p in range(n) for t in range(p + 1, n)), key=lambda pt: curve[pt[0]] - curve[pt[1]])
        w = window(rs[0])
        dips = [bl[p] - bl[t] for bl in blocks]
        late = [bl[p] - mean(r[-w:]) for bl, r in zip(blocks, rs)]
        span = lambda b: f"{b * a.block}–{(b + 1) * a.block}"
        print(f"| {m} | {s or 'defaults'} | {len(rs)} | {span(p)} ({curve[p]:.3f}) | {span(t)} ({curve[t]:.3f}) | {ci(dips)} | {ci(late)} |")

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["budget", "dip"]); ap.add_argument("dir")
    ap.add_argument("--defaults", required=True, help="a config.toml of default settings (any run of `s2es run` with no --set)")
    ap.add_argument("--baseline"); ap.add_argument("--methods"); ap.add_argument("--ratio", type=float, default=1.25)
    ap.add_argument("--block", type=int, default=500)
    a = ap.parse_args()
    DEFAULT.update(tomllib.load(open(a.defaults, "rb")))
    if a.what == "dip":
        return dip(a)
    groups = {}
    for key, p, rows in runs(a.dir):
        w = window(rows)
        groups.setdefault(key, []).append((p, mean(rows[:w]), mean(rows[-w:])))
    base = {k: v for k, v in groups.items() if k[0] == a.baseline}
    wanted = a.methods.split(",")
    rows = []
    for (m, s), v in sorted(groups.items()):
        if m not in wanted: continue
        p = mean([x[0] for x in v])
        near = min(base.items(), key=lambda kv: abs(math.log(mean([x[0] for x in kv[1]]) / p)))
        pb = mean([x[0] for x in near[1]])
        if max(p, pb) / min(p, pb) > a.ratio: continue
        for i, what in ((1, "early"), (2, "converged")):
            d, lo, hi, pv = welch([x[i] for x in v], [x[i] for x in near[1]])
            rows.append([m, s or "defaults", p, near[0][1], pb, what, d, lo, hi, pv])
    order = sorted(range(len(rows)), key=lambda i: rows[i][-1])
    k, running = len(rows), 0.0
    for r, i in enumerate(order):
        running = max(running, min(1.0, (k - r) * rows[i][-1])); rows[i].append(running)
    print("| method | setting | packets | schedule | packets | success | difference [95 % CI] | p | p (Holm) |")
    print("|---|---|---:|---|---:|---|---:|---:|---:|")
    for m, s, p, bs, pb, what, d, lo, hi, pv, ph in rows:
        print(f"| {m} | {s} | {p:.1f} | {bs} | {pb:.1f} | {what} | {d:+.3f} [{lo:+.3f}, {hi:+.3f}] | {pv:.3f} | {ph:.3f} |")

main()

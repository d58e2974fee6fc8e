"""`s2es.runs.read` on real run folders made by the release binary, alone and as a sweep."""

import gzip
import shutil
import subprocess

import pandas as pd
import pytest

from s2es import runs

EPISODE_COLUMNS = "episode,successes,success_rate,mines,collisions,timeouts,steps,packets,communications,coordination,elapsed_ms"


def make_run(s2es_bin, out, seed, *sets):
    subprocess.run(
        [s2es_bin, "run", "--transport", "inproc", "--algo", "s2es-q", "--agents", "2", "--bombs", "2",
         "--episodes", "20", "--seed", str(seed), *(a for s in sets for a in ("--set", s)), "--out", out],
        check=True, capture_output=True,
    )
    return out


@pytest.fixture(scope="module")
def run_dir(s2es_bin, tmp_path_factory):
    return make_run(s2es_bin, tmp_path_factory.mktemp("runs") / "demo", 1)


def test_one_run(run_dir):
    r = runs.read(run_dir)
    assert list(r.episodes.columns) == ["run", *EPISODE_COLUMNS.split(",")]
    assert len(r.episodes) == 20 and set(r.episodes.run) == {"demo"}
    assert list(r.episodes.episode) == list(range(20))
    # Each tank ends each episode exactly once (README, Records).
    ends = r.episodes[["successes", "mines", "collisions", "timeouts"]].sum(axis=1)
    assert (ends == 2).all()
    assert (r.episodes.success_rate == r.episodes.successes / 2).all()

    assert len(r.traffic) == 40 and sorted(set(r.traffic.agent)) == [0, 1]
    assert list(r.traffic.columns[:3]) == ["run", "agent", "episode"]
    assert r.traffic.columns[-1] == "forward_passes_for_others"
    assert {"augmented_sent", "augmented_packets", "augmented_deliveries", "regular_bytes_received"} <= set(r.traffic.columns)
    # Knowledge sends counted by the tanks are the world's communications of the episode.
    per_episode = r.traffic.groupby("episode")[[c for c in r.traffic.columns if c.endswith("_sent") and not c.startswith("coord") and "bytes" not in c]].sum().sum(axis=1)
    assert list(per_episode) == list(r.episodes.communications)

    (c,) = r.config.to_dict("records")
    assert c["run"] == "demo" and c["run.agents"] == 2 and c["run.bombs"] == 2 and c["run.seed"] == 1
    assert c["run.algo"] == "s2es-q" and c["run.max_steps"] == 30 and c["learner.gamma"] == 0.9

    (s,) = r.summary.to_dict("records")
    assert s["status"] == "complete" and s["episodes_done"] == 20 and s["algo"] == "s2es-q"
    assert s["steps"] == r.episodes.steps.sum() and s["packets"] == r.episodes.packets.sum()


def test_a_sweep_folder(s2es_bin, run_dir, tmp_path):
    sweep = tmp_path / "sweep"
    group = sweep / "s2es-q__16x16_a2_b2"
    shutil.copytree(run_dir, group / "seed_1")
    make_run(s2es_bin, group / "seed_2", 2)
    (sweep / "report").mkdir()  # not a run: ignored
    r = runs.read(sweep)
    names = ["s2es-q__16x16_a2_b2/seed_1", "s2es-q__16x16_a2_b2/seed_2"]
    assert list(r.summary.run) == names and list(r.config.run) == names
    assert list(r.config["run.seed"]) == [1, 2]
    assert r.episodes.groupby("run").size().to_dict() == dict.fromkeys(names, 20)
    assert r.traffic.groupby(["run", "agent"]).size().to_dict() == {(n, a): 20 for n in names for a in (0, 1)}
    # Seeds differ, so the runs do.
    one, two = (r.episodes[r.episodes.run == n].reset_index(drop=True) for n in names)
    assert not one.steps.equals(two.steps)
    # The merge the docstring shows: episodes beside their run's settings.
    merged = r.episodes.merge(r.summary[["run", "algo", "agents", "seed"]], on="run")
    assert len(merged) == 40 and set(merged.seed) == {1, 2}


def test_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such folder"):
        runs.read(tmp_path / "missing")
    with pytest.raises(ValueError, match="no run folder"):
        runs.read(tmp_path)


def test_a_failed_run_is_read_with_its_status(run_dir, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(run_dir, broken)
    text = (broken / "summary.json").read_text().replace('"complete"', '"failed"')
    (broken / "summary.json").write_text(text)
    lines = (broken / "episodes.csv").read_text().splitlines()[:6]
    (broken / "episodes.csv").write_text("\n".join(lines) + "\n")
    r = runs.read(broken)
    assert r.summary.status[0] == "failed" and len(r.episodes) == 5
    assert isinstance(r.episodes, pd.DataFrame)


def test_a_bad_file_is_named_and_a_sweep_reads_the_rest(run_dir, tmp_path):
    sweep = tmp_path / "sweep"
    for k in (1, 2, 3):
        shutil.copytree(run_dir, sweep / f"seed_{k}")
    (sweep / "seed_2" / "summary.json").write_text('{"status": ')
    with pytest.raises(ValueError, match=r"seed_2/summary.json: not JSON"):
        runs.read(sweep / "seed_2")
    with pytest.warns(UserWarning, match=r"left out 1 of 3 runs: .*seed_2/summary.json: not JSON"):
        r = runs.read(sweep)
    assert sorted(set(r.episodes.run)) == ["seed_1", "seed_3"]
    (sweep / "seed_3" / "config.toml").write_text("[run\n")
    with pytest.warns(UserWarning, match=r"seed_3/config.toml: not TOML"):
        r = runs.read(sweep)
    assert sorted(set(r.episodes.run)) == ["seed_1"]


def test_compact_traffic_reads_as_plain(s2es_bin, run_dir, tmp_path):
    out = make_run(s2es_bin, tmp_path / "gz", 1, "records.traffic=csv.gz")
    assert sorted(p.name for p in (out / "traffic").iterdir()) == ["agent_0.csv.gz", "agent_1.csv.gz"]
    plain, compact = runs.read(run_dir).traffic, runs.read(out).traffic
    assert compact.drop(columns="run").equals(plain.drop(columns="run"))
    # A killed run's file ends without the gzip trailer: its whole rows still read.
    raw = (out / "traffic" / "agent_0.csv.gz").read_bytes()
    (out / "traffic" / "agent_0.csv.gz").write_bytes(raw[:-8])
    with pytest.raises(EOFError):
        gzip.decompress(raw[:-8])
    cut = runs.read(out).traffic
    assert len(cut[cut.agent == 0]) == 20


def test_compact_episodes_read_as_plain(s2es_bin, run_dir, tmp_path):
    out = make_run(s2es_bin, tmp_path / "gz-episodes", 1, "records.episodes=csv.gz")
    assert (out / "episodes.csv.gz").is_file() and not (out / "episodes.csv").exists()
    plain, compact = runs.read(run_dir).episodes, runs.read(out).episodes
    without_timing = lambda f: f.drop(columns=["run", "elapsed_ms"])  # noqa: E731
    assert without_timing(compact).equals(without_timing(plain))
    assert runs.run_folders(tmp_path) == [out]

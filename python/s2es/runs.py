"""Run folders of ``s2es run`` and sweep folders of ``s2es experiment`` as pandas DataFrames.

The column meanings are those of the README's "Records" section; nothing is renamed or recomputed,
each frame only gains a ``run`` column (and ``agent`` for traffic) saying where a row came from.
"""

from __future__ import annotations

import io
import json
import os
import tomllib
import warnings
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from s2es import _native

CONFIG = "config.toml"
EPISODES = "episodes.csv"
EPISODES_GZ = "episodes.csv.gz"
SUMMARY = "summary.json"
TRAFFIC_DIR = "traffic"


@dataclass
class Records:
    """Every run found under one folder, one frame per kind of record.

    - ``episodes``: ``episodes.csv`` rows (one per episode), with ``run``; ``records.episodes =
      "csv.gz"`` (a sweep's default) writes them compressed as ``episodes.csv.gz``, read the same.
    - ``traffic``: ``traffic/agent_<i>.csv`` rows (one per episode per tank), with ``run`` and ``agent``;
      a run of ``records.traffic = "csv.gz"`` has them compressed as ``agent_<i>.csv.gz``, read the same.
    - ``config``: one row per run, the resolved ``config.toml`` as ``section.key`` columns.
    - ``summary``: one row per run, the fields of ``summary.json`` (``status`` says complete, running
      or failed; only complete runs are whole).

    ``run`` is ``<algorithm>__<scenario>/seed_<k>`` for a run of a sweep (its path inside the folder
    read) and the folder's own name when a single run folder is read; join on it, e.g.
    ``r.episodes.merge(r.summary[["run", "algo", "agents", "seed"]], on="run")``.
    """

    episodes: pd.DataFrame
    traffic: pd.DataFrame
    config: pd.DataFrame
    summary: pd.DataFrame


def _episodes(d: Path) -> Path:
    """The folder's episode rows as the run wrote them: plain, else compressed."""
    return d / EPISODES if (d / EPISODES).is_file() or not (d / EPISODES_GZ).is_file() else d / EPISODES_GZ


def _is_run(d: Path) -> bool:
    return (d / CONFIG).is_file() and _episodes(d).is_file()


def run_folders(root) -> list[Path]:
    """The run folders at or under ``root``, in sorted order (a run folder's own subfolders are
    never runs)."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such folder")
    if _is_run(root):
        return [root]
    found = []
    for here, dirs, _ in os.walk(root):
        dirs.sort()
        if _is_run(Path(here)):
            found.append(Path(here))
            dirs.clear()
    return found


def _flatten(table: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in table.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _with_run(frame: pd.DataFrame, name: str, **extra) -> pd.DataFrame:
    frame.insert(0, "run", name)
    for i, (k, v) in enumerate(extra.items(), start=1):
        frame.insert(i, k, v)
    return frame


def _read_csv(path: Path) -> pd.DataFrame:
    try:
        # Plain or compressed, by the project's one reader of record files (a compressed file cut
        # short by a killed run still gives its whole rows, which pandas' own gzip would refuse).
        return pd.read_csv(io.BytesIO(_native.read_record(str(path))))
    except pd.errors.EmptyDataError:
        # A run killed before its header was flushed: no rows, no columns.
        return pd.DataFrame()


class _BadRun(Exception):
    """A run folder whose file cannot be read: the file and why, in one line."""


def _read_run(d: Path, name: str):
    def bad(path: Path, why) -> _BadRun:
        return _BadRun(f"{path}: {why}")

    try:
        episodes = _with_run(_read_csv(_episodes(d)), name)
    except (OSError, ValueError, pd.errors.ParserError) as e:
        raise bad(_episodes(d), e) from None
    tdir = d / TRAFFIC_DIR
    logs = [*tdir.glob("agent_*.csv"), *tdir.glob("agent_*.csv.gz")] if tdir.is_dir() else []
    agent = lambda p: int(p.name.split(".")[0].split("_")[1])  # noqa: E731
    traffic = []
    for f in sorted(logs, key=agent):
        try:
            traffic.append(_with_run(_read_csv(f), name, agent=agent(f)))
        except (OSError, ValueError, pd.errors.ParserError) as e:
            raise bad(f, e) from None
    try:
        with open(d / CONFIG, "rb") as fh:
            cfg = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise bad(d / CONFIG, f"not TOML: {e}") from None
    except OSError as e:
        raise bad(d / CONFIG, e) from None
    s = {"run": name}
    if (d / SUMMARY).is_file():
        try:
            summary = json.loads((d / SUMMARY).read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise bad(d / SUMMARY, f"not JSON: {e}") from None
        if not isinstance(summary, dict):
            raise bad(d / SUMMARY, f"not a JSON object but {type(summary).__name__}")
        s.update(summary)
    return episodes, traffic, {"run": name, **_flatten(cfg)}, s


def read(folder) -> Records:
    """Reads a run folder, or every run folder under a sweep folder (at any depth, as ``s2es report``
    does). Raises ``FileNotFoundError`` for a missing folder and ``ValueError`` when it holds no run, or
    when its one run cannot be read (naming the file). In a sweep, a run that cannot be read is left
    out with a warning that names its file, and the others are read."""
    root = Path(folder)
    dirs = run_folders(root)
    if not dirs:
        raise ValueError(f"{root}: no run folder ({CONFIG} + {EPISODES}) in it or under it")
    episodes, traffic, config, summary = [], [], [], []
    left_out = []
    for d in dirs:
        name = d.name if d == root else d.relative_to(root).as_posix()
        try:
            e, t, c, s = _read_run(d, name)
        except _BadRun as why:
            if len(dirs) == 1:
                raise ValueError(str(why)) from None
            left_out.append(str(why))
            continue
        episodes.append(e)
        traffic.extend(t)
        config.append(c)
        summary.append(s)
    if left_out:
        warnings.warn(f"left out {len(left_out)} of {len(dirs)} runs: " + "; ".join(left_out), stacklevel=2)
    if not episodes:
        raise ValueError(f"{root}: no run could be read: " + "; ".join(left_out))
    concat = lambda frames: pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()  # noqa: E731
    return Records(
        episodes=concat(episodes),
        traffic=concat(traffic),
        config=pd.DataFrame(config),
        summary=pd.DataFrame(summary),
    )

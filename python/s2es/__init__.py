"""The S²ES reproduction's Minefield Navigation Task for Python.

- ``s2es.mnt.parallel_env(...)``: the minefield as a PettingZoo ``ParallelEnv``, stepped by the
  project's Rust world crate (the same dynamics its conformance fixtures check).
- ``s2es.runs.read(dir)``: a run folder or a sweep folder of ``s2es run`` / ``s2es experiment`` as
  pandas DataFrames.
- ``s2es.wire``: the tank protocol's payloads (docs/protocol.md §6) as ctypes structures, with the
  protocol's iceoryx2 type names.
"""

from s2es import mnt, runs, wire

__all__ = ["mnt", "runs", "wire"]

"""Where the tests find the repository's files and the real `s2es` binary."""

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FIXTURES = REPO / "world" / "tests" / "fixtures" / "mnt-conformance.json"


@pytest.fixture(scope="session")
def s2es_bin() -> Path:
    """The release `s2es` binary (`S2ES_BIN` overrides); its absence fails, never skips, so CI can't
    pass without the comparisons that need it."""
    path = Path(os.environ.get("S2ES_BIN", REPO / "target" / "release" / "s2es"))
    if not path.is_file():
        pytest.fail(f"{path} not found: build it with `cargo build --release -p s2es-launch --bins` (or set S2ES_BIN)")
    return path

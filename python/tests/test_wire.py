"""s2es.wire against docs/protocol.md §6: a Python tank is written from the spec, so a ctypes layout,
an offset or a type name that drifts from the spec's tables fails here (and the spec's tables are
checked against the Rust types by common/iox/tests/protocol_doc.rs)."""

import ctypes
import re
from pathlib import Path

import pytest

from s2es import wire

DOC = Path(__file__).resolve().parents[2] / "docs" / "protocol.md"


def sections(text: str) -> dict:
    """Every ``### `Type` `` section: (type name, size, align, [(field, type, offset, size)])."""
    out = {}
    lines = [l.strip() for l in text.splitlines()]
    for i, line in enumerate(lines):
        m = re.fullmatch(r"### `(.+)`", line)
        if not m:
            continue
        head = next(l for l in lines[i + 1 :] if l)
        name, size, align = re.fullmatch(r"Type name: `(.+)` · size (\d+) · align (\d+)", head).groups()
        start = lines.index("| field | type | offset | size |", i) + 2
        rows = []
        for row in lines[start:]:
            if not row.startswith("|"):
                break
            f, t, o, s = (c.strip() for c in row.strip("|").split("|"))
            rows.append((f, t, int(o), int(s)))
        assert m.group(1) not in out, f"two sections of {m.group(1)}"
        out[m.group(1)] = (name, int(size), int(align), rows)
    return out


PRIMITIVES = {ctypes.c_uint8: "u8", ctypes.c_uint32: "u32", ctypes.c_uint64: "u64", ctypes.c_float: "f32"}


def spelled(t) -> str:
    """A ctypes type as the spec writes it: `u32`, `[f32; 18]`, `WorldMsg`."""
    if t in PRIMITIVES:
        return PRIMITIVES[t]
    if issubclass(t, ctypes.Array):
        return f"[{spelled(t._type_)}; {t._length_}]"
    return next(k for k, v in wire.PAYLOADS.items() if v is t)


def layout(t) -> tuple:
    fields = [(f, spelled(ft), getattr(t, f).offset, getattr(t, f).size) for f, ft in t._fields_]
    return (t.type_name(), ctypes.sizeof(t), ctypes.alignment(t), fields)


def test_every_payload_is_laid_out_as_the_spec_says():
    doc = sections(DOC.read_text())
    assert sorted(doc) == sorted(wire.PAYLOADS), "the spec's payload sections and s2es.wire's types"
    wrong = [f"{h}: the spec says {doc[h]}, s2es.wire {layout(t)}" for h, t in wire.PAYLOADS.items() if doc[h] != layout(t)]
    assert not wrong, "\n".join(wrong)


def test_the_spec_speaks_this_protocol_version():
    title = DOC.read_text().splitlines()[0]
    assert title == f"# The tank protocol (protocol version {wire.PROTOCOL_VERSION})"


def test_a_set_names_its_tanks():
    ids = [0, 63, 64, 129, wire.MAX_AGENTS - 1]
    s = wire.Senders.of(ids)
    assert s.ids() == ids
    assert list(s.words) == [1 | 1 << 63, 1, 1 << 1, 1 << 63]
    with pytest.raises(ValueError, match="tank 256 is outside"):
        wire.Senders.of([wire.MAX_AGENTS])
    # A world message's set sits where the spec puts it, in the bytes a Rust process reads.
    m = wire.WorldMsg(senders=wire.Senders.of([2, 65]))
    raw = bytes(m)
    assert int.from_bytes(raw[16:24], "little") == 1 << 2 and int.from_bytes(raw[24:32], "little") == 1 << 1

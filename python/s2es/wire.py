"""The tank protocol's payloads as ctypes structures, written from ``docs/protocol.md`` §6.

Every type that crosses a process boundary, with the protocol's own iceoryx2 type name
(``type_name()``, which the ``iceoryx2`` package's ``get_type_name`` asks for), so that a Python tank
opens the same services as the Rust processes: the same name, size and alignment, or iceoryx2 refuses
the port. ``python/tests/test_wire.py`` checks every layout against the spec's tables, which
``common/iox/tests/protocol_doc.rs`` checks against the Rust types.
"""

import ctypes

#: ``PROTOCOL_VERSION`` of ``common/src/messages.rs``: the ``s2es.protocol`` attribute and Hello's version.
PROTOCOL_VERSION = 9
#: Most tanks a run may have: the width of a :class:`Senders` set.
MAX_AGENTS = 256
#: ``AgentMsg.action`` of a tank that does not act.
NO_ACTION = 255
OBS_LEN = 18
N_ACTIONS = 5

Observation = ctypes.c_float * OBS_LEN


class _Named(ctypes.Structure):
    """A payload with the protocol's type name."""

    NAME = ""

    @classmethod
    def type_name(cls) -> str:
        return cls.NAME


class Senders(_Named):
    """A set of tanks: tank j at bit j % 64 of ``words[j // 64]``."""

    NAME = "s2es::Senders"
    _fields_ = [("words", ctypes.c_uint64 * (MAX_AGENTS // 64))]

    @classmethod
    def of(cls, ids) -> "Senders":
        s = cls()
        for i in ids:
            if not 0 <= i < MAX_AGENTS:
                raise ValueError(f"tank {i} is outside 0..{MAX_AGENTS}")
            s.words[i // 64] |= 1 << (i % 64)
        return s

    def ids(self) -> list[int]:
        """The tanks in the set, in id order."""
        return [w * 64 + b for w, word in enumerate(self.words) for b in range(64) if word >> b & 1]


class WorldMsg(_Named):
    NAME = "s2es::WorldMsg"
    _fields_ = [
        ("episode", ctypes.c_uint32),
        ("step", ctypes.c_uint32),
        ("knowledge", ctypes.c_uint32),
        ("reward", ctypes.c_float),
        ("senders", Senders),
        ("phase", ctypes.c_uint8),
        ("end", ctypes.c_uint8),
        ("terminated", ctypes.c_uint8),
        ("truncated", ctypes.c_uint8),
        ("active", ctypes.c_uint8),
        ("valid", ctypes.c_uint8),
        ("episode_over", ctypes.c_uint8),
        ("starts_next", ctypes.c_uint8),
        ("obs", Observation),
        ("first_active", ctypes.c_uint8),
        ("first_valid", ctypes.c_uint8),
        ("_pad", ctypes.c_uint8 * 2),
        ("first_obs", Observation),
        ("_tail", ctypes.c_uint8 * 4),
    ]


class AgentMsg(_Named):
    NAME = "s2es::AgentMsg"
    _fields_ = [
        ("agent", ctypes.c_uint32),
        ("episode", ctypes.c_uint32),
        ("step", ctypes.c_uint32),
        ("version", ctypes.c_uint32),
        ("communications", ctypes.c_uint32),
        ("packets", ctypes.c_uint32),
        ("answered", Senders),
        ("phase", ctypes.c_uint8),
        ("action", ctypes.c_uint8),
        ("_pad", ctypes.c_uint8 * 6),
    ]


#: The first fields of every message a tank sends another (an answer names its asker between them).
_FROM = [("sender", ctypes.c_uint32), ("episode", ctypes.c_uint32), ("step", ctypes.c_uint32)]


class AugmentedExperience(_Named):
    NAME = "s2es::AugmentedExperience"
    _fields_ = _FROM + [
        ("y", ctypes.c_float),
        ("q", ctypes.c_float),
        ("action", ctypes.c_uint8),
        ("has_q", ctypes.c_uint8),
        ("_pad", ctypes.c_uint8 * 2),
        ("obs", Observation),
    ]


class RegularExperience(_Named):
    NAME = "s2es::RegularExperience"
    _fields_ = _FROM + [
        ("reward", ctypes.c_float),
        ("action", ctypes.c_uint8),
        ("next_valid", ctypes.c_uint8),
        ("terminal", ctypes.c_uint8),
        ("_pad", ctypes.c_uint8),
        ("obs", Observation),
        ("next_obs", Observation),
    ]


class Inquiry(_Named):
    NAME = "s2es::Inquiry"
    _fields_ = _FROM + [
        ("valid", ctypes.c_uint8),
        ("_pad", ctypes.c_uint8 * 3),
        ("obs", Observation),
    ]


class Answer(_Named):
    NAME = "s2es::Answer"
    _fields_ = [
        ("sender", ctypes.c_uint32),
        ("asker", ctypes.c_uint32),
        ("episode", ctypes.c_uint32),
        ("step", ctypes.c_uint32),
        ("q", ctypes.c_float),
        ("action", ctypes.c_uint8),
        ("_pad", ctypes.c_uint8 * 3),
    ]


def _stamped(msg: type) -> type:
    """A slot's value: the round it belongs to, then the message; named after the message."""
    return type(
        f"Stamped{msg.__name__}",
        (_Named,),
        {"NAME": f"s2es::Stamped<{msg.NAME}>", "_fields_": [("seq", ctypes.c_uint64), ("msg", msg)]},
    )


#: The slot values of the blackboards: coordination (``coord/world``, ``coord/replies/agent_<i>``)
#: and knowledge (``knowledge/<kind>/agent_<j>``).
STAMPED = {t: _stamped(t) for t in (WorldMsg, AgentMsg, AugmentedExperience, RegularExperience, Inquiry, Answer)}

#: Every type that crosses a process boundary, by the heading of its section in docs/protocol.md §6.
PAYLOADS = {
    **{t.__name__: t for t in (WorldMsg, AgentMsg, Senders, AugmentedExperience, RegularExperience, Inquiry, Answer)},
    **{f"Stamped<{m.__name__}>": s for m, s in STAMPED.items()},
}

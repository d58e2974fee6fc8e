//! The bytes of one message on the network: a 7-byte header (magic `S2`, protocol version, tag), then
//! every field of the `#[repr(C)]` payload in declaration order, little-endian. Written field by field
//! (no padding bytes, no host byte order), and read back the same way with every length checked: a
//! short, long or foreign frame is a [`Rejection`] naming what is wrong, never a panic.

use s2es_common::checks::Rejection;
use s2es_common::messages::{
    AgentMsg, Answer, AugmentedExperience, Inquiry, Knowledge, KnowledgeKind, OBS_LEN, RegularExperience, Senders,
    WorldMsg,
};

const MAGIC: [u8; 2] = *b"S2";
/// Magic, version, tag.
pub const HEADER_BYTES: usize = 2 + 4 + 1;
const TAG_WORLD: u8 = 0xF0;
const TAG_REPLY: u8 = 0xF1;

fn rejection(field: &str, why: impl Into<String>) -> Rejection {
    Rejection { field: field.to_string(), why: why.into() }
}

/// A value that goes on the wire field by field.
trait Wire: Sized {
    fn put(&self, out: &mut Vec<u8>);
    fn take(r: &mut Reader<'_>) -> Option<Self>;
}

struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn bytes<const N: usize>(&mut self) -> Option<[u8; N]> {
        let (head, rest) = self.0.split_first_chunk::<N>()?;
        self.0 = rest;
        Some(*head)
    }
}

macro_rules! wire_number {
    ($($t:ty),*) => {$(
        impl Wire for $t {
            fn put(&self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn take(r: &mut Reader<'_>) -> Option<Self> {
                r.bytes().map(<$t>::from_le_bytes)
            }
        }
    )*};
}
wire_number!(u8, u32, u64, f32);

impl<T: Wire + Copy + Default, const N: usize> Wire for [T; N] {
    fn put(&self, out: &mut Vec<u8>) {
        self.iter().for_each(|v| v.put(out));
    }
    fn take(r: &mut Reader<'_>) -> Option<Self> {
        let mut a = [T::default(); N];
        for v in &mut a {
            *v = T::take(r)?;
        }
        Some(a)
    }
}

/// Every field, named: a field added to a payload and forgotten here does not compile.
macro_rules! wire_struct {
    ($t:ident { $($f:ident),* $(,)? }) => {
        impl Wire for $t {
            fn put(&self, out: &mut Vec<u8>) {
                $(self.$f.put(out);)*
            }
            fn take(r: &mut Reader<'_>) -> Option<Self> {
                Some($t { $($f: Wire::take(r)?),* })
            }
        }
    };
}
wire_struct!(WorldMsg {
    episode,
    step,
    knowledge,
    reward,
    senders,
    phase,
    end,
    terminated,
    truncated,
    active,
    valid,
    episode_over,
    starts_next,
    obs,
    first_active,
    first_valid,
    _pad,
    first_obs,
    _tail,
});
wire_struct!(Senders { words });
wire_struct!(AgentMsg { agent, episode, step, version, communications, packets, answered, phase, action, _pad });
wire_struct!(AugmentedExperience { sender, episode, step, y, q, action, has_q, _pad, obs });
wire_struct!(RegularExperience { sender, episode, step, reward, action, next_valid, terminal, _pad, obs, next_obs });
wire_struct!(Inquiry { sender, episode, step, valid, _pad, obs });
wire_struct!(Answer { sender, asker, episode, step, q, action, _pad });

const _: () = assert!(OBS_LEN == 18, "the wire format carries 18 observation values");

fn header(tag: u8, version: u32, out: &mut Vec<u8>) {
    out.extend_from_slice(&MAGIC);
    version.put(out);
    out.push(tag);
}

/// A frame's body after its header is checked: right magic, version and tag.
fn body(frame: &[u8], tag: u8, version: u32) -> Result<Reader<'_>, Rejection> {
    let mut r = Reader(frame);
    if frame.len() >= 2 && frame.len() < HEADER_BYTES {
        return Err(rejection("frame", "ends inside its header"));
    }
    if r.bytes::<2>() != Some(MAGIC) {
        return Err(rejection("frame", format!("is not an s2es message ({} bytes)", frame.len())));
    }
    let theirs = u32::take(&mut r).ok_or_else(|| rejection("frame", "ends inside its header"))?;
    if theirs != version {
        return Err(rejection("version", format!("is protocol {theirs}, this process speaks {version}")));
    }
    let got = u8::take(&mut r).ok_or_else(|| rejection("frame", "ends inside its header"))?;
    if got != tag {
        return Err(rejection("tag", format!("is {got}, expected {tag}")));
    }
    Ok(r)
}

fn whole<T: Wire>(mut r: Reader<'_>, what: &str) -> Result<T, Rejection> {
    let v = T::take(&mut r).ok_or_else(|| rejection("frame", format!("is too short for {what}")))?;
    if !r.0.is_empty() {
        return Err(rejection("frame", format!("has {} bytes after {what}", r.0.len())));
    }
    Ok(v)
}

fn kind_tag(kind: KnowledgeKind) -> u8 {
    kind as u8
}

/// World → one agent.
pub fn encode_world(m: &WorldMsg, version: u32, out: &mut Vec<u8>) {
    out.clear();
    header(TAG_WORLD, version, out);
    m.put(out);
}

pub fn decode_world(frame: &[u8], version: u32) -> Result<WorldMsg, Rejection> {
    whole(body(frame, TAG_WORLD, version)?, "a world message")
}

/// One agent → world.
pub fn encode_reply(m: &AgentMsg, version: u32, out: &mut Vec<u8>) {
    out.clear();
    header(TAG_REPLY, version, out);
    m.put(out);
}

pub fn decode_reply(frame: &[u8], version: u32) -> Result<AgentMsg, Rejection> {
    whole(body(frame, TAG_REPLY, version)?, "a reply")
}

/// Zenoh's batch (`transport/link/tx/batch_size`, 65 535 bytes by default) less room for its own
/// framing: the largest frame a low-latency link carries, which cannot split a message.
const ONE_BATCH: usize = 60_000;

/// Whether every frame of a run with episodes of at most `max_steps` transitions fits one batch of a
/// low-latency link: an episode's frame is the largest (a coordination frame or an experience is a
/// few hundred bytes).
pub fn fits_one_batch(max_steps: usize) -> bool {
    HEADER_BYTES + size_of::<u32>() + max_steps.saturating_mul(size_of::<RegularExperience>()) <= ONE_BATCH
}

/// Knowledge of any kind; an episode is its length (u32) and its transitions.
pub fn encode_knowledge(k: &Knowledge, version: u32, out: &mut Vec<u8>) {
    out.clear();
    header(kind_tag(k.kind()), version, out);
    match k {
        Knowledge::Augmented(m) => m.put(out),
        Knowledge::Regular(m) => m.put(out),
        Knowledge::Inquiry(m) => m.put(out),
        Knowledge::Answer(m) => m.put(out),
        Knowledge::Episode(e) => {
            (e.len() as u32).put(out);
            e.iter().for_each(|t| t.put(out));
        }
    }
}

/// Knowledge of `kind`; an episode longer than `max_len` transitions is refused before it is read.
pub fn decode_knowledge(
    frame: &[u8],
    kind: KnowledgeKind,
    version: u32,
    max_len: usize,
) -> Result<Knowledge, Rejection> {
    let r = body(frame, kind_tag(kind), version)?;
    let what = kind.label();
    Ok(match kind {
        KnowledgeKind::Augmented => Knowledge::Augmented(whole(r, what)?),
        KnowledgeKind::Regular => Knowledge::Regular(whole(r, what)?),
        KnowledgeKind::Inquiry => Knowledge::Inquiry(whole(r, what)?),
        KnowledgeKind::Answer => Knowledge::Answer(whole(r, what)?),
        KnowledgeKind::Episode => {
            let mut r = r;
            let len = u32::take(&mut r).ok_or_else(|| rejection("frame", "is too short for an episode"))? as usize;
            if len > max_len {
                return Err(rejection("length", format!("is {len} transitions, more than max_steps {max_len}")));
            }
            // The transition has no padding of its own (messages.rs tests its size), so its wire size is it.
            let each = size_of::<RegularExperience>();
            if r.0.len() != len * each {
                return Err(rejection(
                    "frame",
                    format!("holds {} bytes for {len} transitions of {each} bytes", r.0.len()),
                ));
            }
            let mut e = Vec::with_capacity(len);
            for _ in 0..len {
                e.push(RegularExperience::take(&mut r).ok_or_else(|| rejection("frame", "ends inside a transition"))?);
            }
            Knowledge::Episode(e)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use s2es_common::messages::{PROTOCOL_VERSION, Phase};

    fn regular(step: u32) -> RegularExperience {
        RegularExperience {
            sender: 2,
            episode: 7,
            step,
            reward: 0.25,
            action: 3,
            next_valid: 0b11111,
            terminal: 1,
            _pad: 0,
            obs: [0.5; OBS_LEN],
            next_obs: [0.125; OBS_LEN],
        }
    }

    #[test]
    fn every_payload_round_trips() {
        let v = PROTOCOL_VERSION;
        let mut buf = Vec::new();
        let mut w = WorldMsg::new(Phase::Outcome, 3, 4);
        w.reward = -0.5;
        w.obs[17] = 1.0;
        encode_world(&w, v, &mut buf);
        assert_eq!(decode_world(&buf, v).unwrap(), w);
        let a = AgentMsg::reply_to(5, &w);
        encode_reply(&a, v, &mut buf);
        assert_eq!(decode_reply(&buf, v).unwrap(), a);
        let aug = AugmentedExperience {
            sender: 1,
            episode: 2,
            step: 3,
            y: 0.75,
            q: 0.5,
            action: 4,
            has_q: 1,
            _pad: [0; 2],
            obs: [0.25; OBS_LEN],
        };
        let inquiry = Inquiry { sender: 1, episode: 2, step: 3, valid: 7, _pad: [0; 3], obs: [1.0; OBS_LEN] };
        let answer = Answer { sender: 1, asker: 0, episode: 2, step: 3, q: 0.5, action: 1, _pad: [0; 3] };
        for k in [
            Knowledge::Augmented(aug),
            Knowledge::Regular(regular(1)),
            Knowledge::Inquiry(inquiry),
            Knowledge::Answer(answer),
            Knowledge::Episode(vec![regular(0), regular(1), regular(2)]),
        ] {
            encode_knowledge(&k, v, &mut buf);
            assert_eq!(decode_knowledge(&buf, k.kind(), v, 30).unwrap(), k);
        }
    }

    #[test]
    fn a_bad_frame_is_named_not_read() {
        let v = PROTOCOL_VERSION;
        let mut buf = Vec::new();
        encode_reply(&AgentMsg::reply_to(1, &WorldMsg::new(Phase::Hello, 0, 0)), v, &mut buf);
        assert_eq!(decode_reply(&buf, v + 1).unwrap_err().field, "version");
        assert_eq!(decode_world(&buf, v).unwrap_err().field, "tag");
        assert_eq!(decode_reply(&buf[..buf.len() - 1], v).unwrap_err().field, "frame");
        let mut long = buf.clone();
        long.push(0);
        assert_eq!(decode_reply(&long, v).unwrap_err().field, "frame");
        assert_eq!(decode_reply(b"GET / HTTP/1.1", v).unwrap_err().field, "frame");
        assert_eq!(decode_reply(&[], v).unwrap_err().field, "frame");
        let ep = Knowledge::Episode(vec![regular(0), regular(1)]);
        encode_knowledge(&ep, v, &mut buf);
        assert_eq!(decode_knowledge(&buf, KnowledgeKind::Episode, v, 1).unwrap_err().field, "length");
        // A length that claims more transitions than the frame holds is refused before allocating.
        buf[HEADER_BYTES..HEADER_BYTES + 4].copy_from_slice(&3u32.to_le_bytes());
        assert_eq!(decode_knowledge(&buf, KnowledgeKind::Episode, v, 30).unwrap_err().field, "frame");
    }
}

//! Coordination slots: the world's messages and the agents' replies live in iceoryx2 blackboards, one
//! slot per agent and direction, each written by its one sender and read by its one receiver.
//!
//! Why not publish-subscribe: lockstep keeps at most one message in flight per slot, so a queue buys
//! nothing, and it costs. With N + 1 yield-polling processes on 2 cores every process's work in a
//! round adds to the round almost in full (the cores spend it between context switches), and a
//! pub-sub round trip (loan, send, receive, sample release, about 2 µs per agent after a switch) was
//! most of what made an empty round dearer than a plain barrier of as many processes. A slot is read
//! by polling one shared word (its write counter) and copying the value when that moved.
//!
//! Every slot value carries the round's sequence number ([`Stamped::seq`]): a receiver takes a value
//! once, when it carries the round it expects; the value it already took is no news (a blackboard read
//! may report a move that was not one); any other number is refused, naming the sender.
//!
//! Knowledge travels in slots too (`knowledge.rs`), stamped with the round its sender wrote it in.

use std::fmt::Debug;
use std::time::{Duration, Instant};

use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::port::reader::{BlackboardValue, EntryHandle, Reader};
use iceoryx2::port::writer::{EntryHandleMut, Writer};
use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeSpecifier, AttributeValue};
use iceoryx2::service::builder::blackboard::{BlackboardCreateError, BlackboardOpenError};
use iceoryx2::service::messaging_pattern::MessagingPattern;
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::blackboard::PortFactory;

use crate::service::{
    Ipc, NODE_MARGIN, PROTOCOL_ATTRIBUTE, attribute, middleware, service_name, service_version, version_mismatch,
    version_verifier,
};

use s2es_common::messages::{AgentMsg, Answer, AugmentedExperience, Inquiry, RegularExperience, WorldMsg};
use s2es_transport::TransportError;

/// The service attribute that carries the digest of the run configuration of the process that made it.
pub const CONFIG_ATTRIBUTE: &str = "s2es.config";

/// A slot's value: a message and the round it belongs to (rounds count from 1; 0 is "none yet").
#[derive(Debug, Clone, Copy)]
#[repr(C)]
pub struct Stamped<T: Slotted> {
    pub seq: u64,
    pub msg: T,
}

/// A message that travels in a slot, and the protocol's type name of its slot value.
pub trait Slotted: ZeroCopySend + Copy + Debug + 'static {
    /// `s2es::Stamped<` + the message's own type name + `>`.
    const STAMPED: &'static str;
}

macro_rules! slotted {
    ($($t:ty => $name:literal),* $(,)?) => {$(
        impl Slotted for $t {
            const STAMPED: &'static str = $name;
        }
    )*};
}
slotted!(
    WorldMsg => "s2es::Stamped<s2es::WorldMsg>",
    AgentMsg => "s2es::Stamped<s2es::AgentMsg>",
    AugmentedExperience => "s2es::Stamped<s2es::AugmentedExperience>",
    RegularExperience => "s2es::Stamped<s2es::RegularExperience>",
    Inquiry => "s2es::Stamped<s2es::Inquiry>",
    Answer => "s2es::Stamped<s2es::Answer>",
);

// SAFETY: `#[repr(C)]`, a u64 and a `ZeroCopySend` message: self-contained, no pointers. By hand, not
// derived: the derive's `#[type_name]` gives every instantiation one name, and without it iceoryx2
// names the value by its Rust module path, which a refactor changes under every foreign tank.
unsafe impl<T: Slotted> ZeroCopySend for Stamped<T> {
    unsafe fn type_name() -> &'static str {
        T::STAMPED
    }
}

type Board = PortFactory<Ipc, u64>;

/// Pause between two attempts to open or create a slot's service while another process creates it.
const OPEN_RETRY: Duration = Duration::from_micros(200);

/// Where a slot lives: service `name`, `keys` slots (agent i's at key i), `readers` readers.
#[derive(Clone, Copy)]
pub struct SlotSpec<'a> {
    pub name: &'a str,
    pub keys: usize,
    pub readers: usize,
    pub version: u32,
    /// The digest of the run configuration this process read, an attribute of the service beside
    /// the protocol version.
    pub config: u64,
    pub timeout: Duration,
}

/// The writing side of every slot of one service.
pub struct Outbox<T: Slotted> {
    entries: Vec<EntryHandleMut<Ipc, u64, Stamped<T>>>,
    /// Kept: a dropped port leaves the service's port count.
    _writer: Writer<Ipc, u64>,
    board: Board,
}

impl<T: Slotted> Outbox<T> {
    /// The one writer of `place`; `empty` fills the slots until the first write.
    pub fn open(node: &Node<Ipc>, place: SlotSpec, empty: T) -> Result<Outbox<T>, TransportError> {
        let board = open_board(node, place, empty)?;
        let name = place.name;
        let writer = board
            .writer_builder()
            .create()
            .map_err(|e| middleware(format!("cannot create the writer of {name}: {e:?}")))?;
        let entries = (0..place.keys as u64)
            .map(|k| writer.entry::<Stamped<T>>(&k).map_err(|e| layout(name, format!("{e:?}"))))
            .collect::<Result<_, _>>()?;
        Ok(Outbox { entries, _writer: writer, board })
    }

    /// Put `msg` of round `seq` into slot `key`; false if the service has no such slot.
    pub fn write(&self, key: usize, seq: u64, msg: T) -> bool {
        self.entries.get(key).map(|e| e.update_with_copy(Stamped { seq, msg })).is_some()
    }

    /// Readers connected to this service.
    pub fn readers(&self) -> usize {
        self.board.dynamic_config().number_of_readers()
    }

    /// The node of every reader.
    pub fn reader_nodes(&self, note: &mut impl FnMut(&UniqueNodeId)) {
        self.board.dynamic_config().list_readers(|d| {
            note(&d.node_id);
            CallbackProgression::Continue
        });
    }
}

/// The reading side of one slot.
pub struct Inbox<T: Slotted> {
    entry: EntryHandle<Ipc, u64, Stamped<T>>,
    /// The value at the last read (None: not read yet, so the value there is news).
    last: Option<BlackboardValue<Stamped<T>>>,
    /// The round of the last value taken.
    taken: u64,
    /// Kept: a dropped port leaves the service's port count.
    _reader: Reader<Ipc, u64>,
    board: Board,
}

impl<T: Slotted> Inbox<T> {
    /// A reader of slot `key` of `place`.
    pub fn open(node: &Node<Ipc>, place: SlotSpec, key: usize, empty: T) -> Result<Inbox<T>, TransportError> {
        let board = open_board(node, place, empty)?;
        let name = place.name;
        let reader = board
            .reader_builder()
            .create()
            .map_err(|e| middleware(format!("cannot create a reader of {name}: {e:?}")))?;
        let entry = reader.entry::<Stamped<T>>(&(key as u64)).map_err(|e| layout(name, format!("{e:?}")))?;
        Ok(Inbox { entry, last: None, taken: 0, _reader: reader, board })
    }

    /// The slot was written since the last read: worth a [`Inbox::take`]. One shared load.
    #[inline]
    pub fn moved(&self) -> bool {
        self.last.as_ref().is_none_or(|v| !self.entry.is_up_to_date(v))
    }

    /// The message of round `expected` if it is in the slot; None if the slot still holds the value
    /// taken last; Err(the round it carries) for any other round.
    pub fn take(&mut self, expected: u64) -> Result<Option<T>, u64> {
        if !self.moved() {
            return Ok(None);
        }
        let now = self.entry.get();
        let Stamped { seq, msg } = *now;
        self.last = Some(now);
        match seq {
            s if s == self.taken => Ok(None),
            s if s == expected => {
                self.taken = s;
                Ok(Some(msg))
            }
            s => Err(s),
        }
    }

    /// The value in the slot now, whatever its round: a knowledge receiver checks the round itself.
    #[inline]
    pub fn read(&self) -> Stamped<T> {
        *self.entry.get()
    }

    /// Writers connected to this service (0 once its writer has left).
    pub fn writers(&self) -> usize {
        self.board.dynamic_config().number_of_writers()
    }

    /// The node of every writer.
    pub fn writer_nodes(&self, note: &mut impl FnMut(&UniqueNodeId)) {
        self.board.dynamic_config().list_writers(|d| {
            note(&d.node_id);
            CallbackProgression::Continue
        });
    }
}

/// A slot service as the world holds it: no port, only to count the ports of the others.
pub struct Watch {
    board: Board,
}

impl Watch {
    pub fn open<T: Slotted>(node: &Node<Ipc>, place: SlotSpec, empty: T) -> Result<Watch, TransportError> {
        Ok(Watch { board: open_board(node, place, empty)? })
    }

    /// (writers, readers) connected now.
    pub fn connected(&self) -> (usize, usize) {
        let d = self.board.dynamic_config();
        (d.number_of_writers(), d.number_of_readers())
    }

    /// The node of every connected port.
    pub fn port_nodes(&self, note: &mut dyn FnMut(&UniqueNodeId)) {
        let d = self.board.dynamic_config();
        d.list_writers(|p| {
            note(&p.node_id);
            CallbackProgression::Continue
        });
        d.list_readers(|p| {
            note(&p.node_id);
            CallbackProgression::Continue
        });
    }
}

/// Poll the inboxes that `want` selects until one moved or `polls` polls passed, pausing between
/// polls; true if one moved. A tight loop on purpose: every poll of a yield follows a context switch,
/// and what a poll touches after it (code, stack, data pages) adds to what the switch itself costs.
#[inline(never)]
pub fn wait_any<T: Slotted>(inboxes: &[Inbox<T>], want: impl Fn(usize) -> bool, polls: u32, pause: fn()) -> bool {
    for _ in 0..polls {
        if inboxes.iter().enumerate().any(|(i, b)| want(i) && b.moved()) {
            return true;
        }
        pause();
    }
    false
}

fn layout(name: &str, e: String) -> TransportError {
    TransportError::Protocol(format!(
        "service {name} holds other slots than this build's ({e}; world and agents come from different builds)"
    ))
}

/// Open the service of `place`, or create it if no process has yet; every process of the run calls
/// this with the same place, in any order.
fn open_board<T: Slotted>(node: &Node<Ipc>, place: SlotSpec, empty: T) -> Result<Board, TransportError> {
    let SlotSpec { name, keys, readers, version, config, timeout } = place;
    let nodes = readers + 1 + NODE_MARGIN;
    let key = AttributeKey::try_from(PROTOCOL_ATTRIBUTE).map_err(|e| middleware(format!("{e:?}")))?;
    let value = AttributeValue::try_from(version.to_string().as_str()).map_err(|e| middleware(format!("{e:?}")))?;
    let config_key = AttributeKey::try_from(CONFIG_ATTRIBUTE).map_err(|e| middleware(format!("{e:?}")))?;
    let config_value =
        AttributeValue::try_from(format!("{config:016x}").as_str()).map_err(|e| middleware(format!("{e:?}")))?;
    let defined = AttributeSpecifier::new()
        .define(&key, &value)
        .and_then(|d| d.define(&config_key, &config_value))
        .map_err(|e| middleware(format!("{e:?}")))?;
    let required =
        version_verifier(version)?.require(&config_key, &config_value).map_err(|e| middleware(format!("{e:?}")))?;
    let start = Instant::now();
    loop {
        let opened = node
            .service_builder(&service_name(name)?)
            .blackboard_opener::<u64>()
            .max_readers(readers)
            .max_nodes(nodes)
            .open_with_attributes(&required);
        match opened {
            Ok(board) => return Ok(board),
            Err(BlackboardOpenError::IncompatibleAttributes) => {
                return Err(match attribute(node, name, CONFIG_ATTRIBUTE) {
                    // The same protocol, another configuration: `config.toml` changed between the starts.
                    Some(theirs)
                        if service_version(node.config(), name, MessagingPattern::Blackboard)
                            == Some(version.to_string()) =>
                    {
                        TransportError::Protocol(format!(
                            "{} read another configuration (digest {config:016x}) than the run's process that \
                             made {name} (digest {theirs}): start every process of the run from the same config.toml",
                            node.name().as_str()
                        ))
                    }
                    _ => version_mismatch(node.config(), name, MessagingPattern::Blackboard, version),
                });
            }
            Err(BlackboardOpenError::DoesNotExist | BlackboardOpenError::IsMarkedForDestruction) => {}
            // Another process is between writing the service's config and its slots: wait for it.
            Err(e @ (BlackboardOpenError::ServiceInCorruptedState | BlackboardOpenError::HangsInCreation)) => {
                if start.elapsed() >= timeout {
                    return Err(middleware(format!("cannot open service {name}: {e:?}")));
                }
                std::thread::sleep(OPEN_RETRY);
                continue;
            }
            Err(e) => return Err(middleware(format!("cannot open service {name}: {e:?}"))),
        }
        let mut creator = node.service_builder(&service_name(name)?).blackboard_creator::<u64>();
        for k in 0..keys as u64 {
            creator = creator.add::<Stamped<T>>(k, Stamped { seq: 0, msg: empty });
        }
        match creator.max_readers(readers).max_nodes(nodes).create_with_attributes(&defined) {
            Ok(board) => return Ok(board),
            Err(BlackboardCreateError::AlreadyExists | BlackboardCreateError::IsBeingCreatedByAnotherInstance) => {}
            Err(e) => return Err(middleware(format!("cannot create service {name}: {e:?}"))),
        }
        if start.elapsed() >= timeout {
            return Err(middleware(format!("service {name} is still being created after {} ms", timeout.as_millis())));
        }
        std::thread::sleep(OPEN_RETRY);
    }
}

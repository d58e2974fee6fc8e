//! One tank: its network, learner, triggers, replay, and the driver that runs it over a transport.

pub mod checkpoint;
pub mod driver;
pub mod learner;
pub mod network;
#[cfg(feature = "process")]
pub mod process;
pub mod replay;
pub mod trigger;

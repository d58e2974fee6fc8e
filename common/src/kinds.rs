//! Which knowledge kinds a run sends: every process derives the same from the run configuration, so
//! each transport opens exactly the services (iceoryx2) or keys (Zenoh) the run's algorithm uses.

use crate::config::{Config, Shared};
use crate::messages::{KINDS, KnowledgeKind};

/// Which knowledge kinds a run uses; every process derives the same from the run configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KnowledgeServices {
    /// `uses[kind as usize]`.
    pub uses: [bool; KINDS.len()],
    /// Longest shared episode, in transitions.
    pub max_episode_len: usize,
}

impl KnowledgeServices {
    /// Both experience services (what a test of the bus needs).
    pub fn experience() -> KnowledgeServices {
        KnowledgeServices::of(&[KnowledgeKind::Augmented, KnowledgeKind::Regular], 0)
    }

    pub fn of(kinds: &[KnowledgeKind], max_episode_len: usize) -> KnowledgeServices {
        let mut uses = [false; KINDS.len()];
        for &k in kinds {
            uses[k as usize] = true;
        }
        KnowledgeServices { uses, max_episode_len }
    }

    /// Exactly the kinds the run's algorithm sends.
    pub fn of_run(cfg: &Config) -> KnowledgeServices {
        let mut kinds = Vec::new();
        match cfg.transfer().shared {
            Shared::Augmented => kinds.push(KnowledgeKind::Augmented),
            Shared::Regular => kinds.push(KnowledgeKind::Regular),
            Shared::Nothing => {}
        }
        if cfg.advising() {
            kinds.extend([KnowledgeKind::Inquiry, KnowledgeKind::Answer]);
        }
        if cfg.episode_sharing() {
            kinds.push(KnowledgeKind::Episode);
        }
        KnowledgeServices::of(&kinds, cfg.max_steps() as usize)
    }

    pub fn kinds(&self) -> impl Iterator<Item = KnowledgeKind> + '_ {
        KINDS.iter().map(|s| s.kind).filter(|&k| self.uses[k as usize])
    }
}

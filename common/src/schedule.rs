//! The phases of one time step, the one definition both drivers read (docs/architecture.md, "One time
//! step, in phases"): with advising, Advise and Decide come first when a tank asked; then the world
//! steps and every tank gets its Outcome; with experience sharing, Learn; once the episode is over,
//! with episode sharing, EpisodeEnd. The last of these rounds in an episode also starts the next one.

use crate::config::Config;
use crate::messages::Phase;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schedule {
    /// eTL: a tank may ask its peers before it acts (Advise, Decide).
    pub advising: bool,
    /// Experience sharing: a Learn round after every Outcome round.
    pub shares: bool,
    /// Episode sharing: an EpisodeEnd round once the episode is over.
    pub episode_sharing: bool,
}

impl Schedule {
    pub fn of(cfg: &Config) -> Schedule {
        Schedule { advising: cfg.advising(), shares: cfg.transfer().shares(), episode_sharing: cfg.episode_sharing() }
    }

    /// The phase whose round ends an episode (and starts the next).
    pub fn closing(&self) -> Phase {
        match (self.episode_sharing, self.shares) {
            (true, _) => Phase::EpisodeEnd,
            (false, true) => Phase::Learn,
            (false, false) => Phase::Outcome,
        }
    }
}

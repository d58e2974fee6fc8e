//! The analysis: run folders read back into curves, statistics, claims, the frontier, figures and
//! report.md, and greedy episodes of saved policies drawn.

pub mod claims;
pub mod claims_report;
pub mod frontier;
pub mod paper_claims;
pub mod plot;
pub mod report;
pub mod robust;
pub mod runs;
pub mod stats;
pub mod trajectory;

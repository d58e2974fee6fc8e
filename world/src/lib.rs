//! The minefield as pure, seeded functions, its layout files and the world driver; with `process` (a
//! default feature), the world process over the run's transport.

pub mod driver;
pub mod layout;
pub mod minefield;
#[cfg(feature = "process")]
pub mod process;

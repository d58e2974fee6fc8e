pub mod layout;
pub mod minefield;
pub mod driver;
pub mod process;

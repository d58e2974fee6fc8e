pub mod driver;
pub mod layout;
pub mod minefield;
pub mod process;

//! The command line's pieces that `main.rs` shares between commands.

pub mod values;

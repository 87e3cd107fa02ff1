//! The `packline` binary: everything is in [`cli`] (one file per command) and the library.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}

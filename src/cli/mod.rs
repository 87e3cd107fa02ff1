//! The command line: one file per command, each with its `Args` and what it does; `main.rs`
//! only calls [`main`].

mod args;
mod average;
mod check;
mod completions;
mod console;
mod eval;
mod feed;
mod generate;
mod inspect;
mod progress;
mod replay;
mod run;
mod serve;
mod train;
pub mod values;

use std::process::ExitCode;

use anyhow::Result;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "packline",
    version,
    about = "Planner and operator console for robotic parcel-packing lines (MPC-3D-BP)",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// With no subcommand, `packline` is the console: its flags work here too.
    #[command(flatten)]
    console: console::ConsoleArgs,
}

#[derive(Subcommand)]
enum Command {
    /// The operator console on simulated lines (the default with no subcommand).
    Console(console::ConsoleArgs),
    /// Replay an MCAP log in the console.
    Replay(replay::ReplayArgs),
    /// Run one line headless.
    Run(run::RunArgs),
    /// Evaluate planners with the paper's protocol.
    Eval(eval::EvalArgs),
    /// Train the learned policy and critic.
    Train(train::TrainArgs),
    /// Average the weights of models fine-tuned from one another (a model soup).
    Average(average::AverageArgs),
    /// Generate a synthetic parcel stream as CSV on stdout.
    Gen(generate::GenArgs),
    /// Summarise an MCAP log: lines, topics, counts, time span, bins and utilization per mode.
    Inspect(inspect::InspectArgs),
    /// Check a parcel CSV against a bin: rows, parcels, sizes, and every row that is bad.
    Check(check::CheckArgs),
    /// Serve lines to a line controller over TCP (newline-delimited JSON, docs/protocol.md).
    Serve(serve::ServeArgs),
    /// A line-controller stand-in: play a CSV stream into a `packline serve`.
    Feed(feed::FeedArgs),
    /// Shell completions on stdout (`packline completions bash > …/completions/packline`).
    Completions(completions::CompletionsArgs),
    /// The man page (roff) on stdout (`packline man > packline.1 && man -l packline.1`).
    Man,
}

pub fn main() -> ExitCode {
    // Behave like a Unix tool when the reader of stdout goes away (`packline gen | head`).
    // (libc, not signal-hook: this restores the default disposition, which signal-hook, a crate
    // for installing handlers, does not offer.)
    // SAFETY: called first thing, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("packline: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command.unwrap_or(Command::Console(cli.console)) {
        Command::Console(a) => console::exec(a),
        Command::Serve(a) => serve::exec(a),
        Command::Feed(a) => feed::exec(a),
        Command::Replay(a) => replay::exec(a),
        Command::Run(a) => run::exec(a),
        Command::Eval(a) => eval::exec(a),
        Command::Train(a) => train::exec(a),
        Command::Average(a) => average::exec(a),
        Command::Inspect(a) => inspect::exec(a),
        Command::Gen(a) => generate::exec(a),
        Command::Check(a) => check::exec(a),
        Command::Completions(a) => completions::exec(a),
        Command::Man => completions::man(),
    }
}

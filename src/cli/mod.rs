//! The command line: one file per command, each with its `Args` and what it does; `main.rs`
//! only calls [`main`].

mod ab_sim;
mod args;
mod average;
mod check;
mod completions;
mod console;
mod eval;
mod feed;
mod fit;
mod generate;
mod inspect;
mod layout;
mod man;
mod progress;
mod replay;
mod run;
mod serve;
mod site;
mod stdout;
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

/// The examples under each command's `--help`, one table so that each is a line here rather
/// than an attribute; `cli::tests::every_example_in_the_help_parses` parses every one.
const EXAMPLES: &[(&str, &str)] = &[
    (
        "console",
        "  packline                                  the demo: 4 lines, half PROD, half MPC\n  packline --lines 8                        an A/B of MPC against PROD on the same parcels\n  packline console --record demo.mcap       record every line (replay it with `packline replay`)\n  packline console --connect 127.0.0.1:7878   the lines of a running `packline serve`",
    ),
    (
        "replay",
        "  packline replay sample-logs/jd-mpc.mcap   step with . and , (space plays, ? lists the keys)",
    ),
    (
        "run",
        "  packline gen --preset jd-like --n 2000 --seed 1 > s.csv\n  packline run --stream s.csv --planner mpc --budget-ms 20 --record run.mcap\n  packline run --stream s.csv --planner policy --switch-at 1000   PROD, then MPC from step 1000",
    ),
    (
        "eval",
        "  packline eval --stream s.csv --methods policy,mpc --limit 40\n  packline eval --stream pct.csv --bin 10x10x10 --window 150 --stride 150 --model models/pct-discrete.json --methods policy,mpc --json out.json",
    ),
    (
        "train",
        "  packline train --train s.csv --out model.json --budget-s 3600 --seed 1\n  packline train --backbone gopt --train s.csv --out gopt.json --budget-s 3600",
    ),
    (
        "fit",
        "  packline gen --preset jd-like --n 6000 --seed 7 > site.csv\n  packline fit --log site.csv --out fit/ --quick            seconds a stage: a first try\n  packline fit --log site.csv --out fit/                    the real fit (about 80 minutes on 2 cores)\n  packline serve --model fit/set.json --lines 4              serve what it chose",
    ),
    (
        "average",
        "  packline average a.json b.json --out soup.json",
    ),
    (
        "gen",
        "  packline gen --preset jd-like --n 5000 --seed 1 > s.csv\n  packline gen --preset pct-discrete --n 150000 --seed 1 > pct.csv",
    ),
    (
        "inspect",
        "  packline inspect run.mcap\n  packline inspect --json run.mcap\n  packline inspect --recover cut.mcap fixed.mcap   a clean, indexed copy of what can be read",
    ),
    (
        "check",
        "  packline check --stream parcels.csv --bin 94x80x160",
    ),
    (
        "serve",
        "  packline serve --lines 4 --record live.mcap\n  packline serve --resume live.mcap --record live-2.mcap   after a crash: rebuild every line\n  packline serve --listen 0.0.0.0:7878 --token-file token.txt   beyond loopback, with a token",
    ),
    (
        "feed",
        "  packline feed --stream s.csv --lines 4 --rate 5 --deadline-ms 50",
    ),
    (
        "site",
        "  packline site status --connect dock-2=10.0.0.12:7878 --connect dock-3=10.0.0.13:7878\n  packline site watch --connect dock-2=10.0.0.12:7878 --json   a JSON object per changed line",
    ),
    (
        "layout",
        "  packline layout --lines 8 > layout.json   import it in Foxglove (Layout → Import from file)",
    ),
    (
        "ab-sim",
        "  packline run --stream s.csv --planner mpc --seed 1 --json > a.jsonl\n  packline run --stream s.csv --planner mpc --seed 2 --json > b.jsonl\n  packline ab-sim --prod a.jsonl --mpc b.jsonl --shifts 1000 --svg aa.svg   the A/A\n  packline ab-sim --prod a.jsonl --mpc b.jsonl --effect-pp 5                 an A/B of +5 pp",
    ),
    (
        "completions",
        "  packline completions bash > ~/.local/share/bash-completion/completions/packline",
    ),
];

/// The command line, with the examples under each command's help.
pub(crate) fn command() -> clap::Command {
    use clap::CommandFactory;
    let mut cmd = Cli::command();
    for (name, examples) in EXAMPLES {
        cmd = cmd.mut_subcommand(name, |c| c.after_help(format!("Examples:\n{examples}")));
    }
    cmd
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
    /// Fit packline to a site's own log: a model set, chosen on dev and reported on a sealed tail.
    Fit(fit::FitArgs),
    /// Average the weights of models fine-tuned from one another (a model soup).
    Average(average::AverageArgs),
    /// Generate a synthetic parcel stream as CSV on stdout.
    Gen(generate::GenArgs),
    /// Summarise an MCAP log: lines, topics, counts, time span, bins and utilization per mode.
    Inspect(inspect::InspectArgs),
    /// Check a parcel CSV against a bin: rows, parcels, sizes, and every row that is bad.
    Check(check::CheckArgs),
    /// Serve lines to a line controller over TCP (newline-delimited JSON, docs/reference/protocol.md).
    Serve(serve::ServeArgs),
    /// A line-controller stand-in: play a CSV stream into a `packline serve`.
    Feed(feed::FeedArgs),
    /// Every line of a site's controllers at once, headless: `site status`, `site watch`.
    Site(site::SiteArgs),
    /// The Foxglove layout for a log of K lines, on stdout (`packline layout --lines 8 > layout.json`).
    Layout(layout::LayoutArgs),
    /// How often the console's A/B verdict errs when read after every bin: shifts resampled from
    /// two `run --json` runs on one stream (A/A, or A/B with `--effect-pp`).
    AbSim(ab_sim::AbSimArgs),
    /// Shell completions on stdout (`packline completions bash > …/completions/packline`).
    Completions(completions::CompletionsArgs),
    /// The man pages (roff): the main one on stdout (`packline man > packline.1 && man -l
    /// packline.1`), or one per command into `--dir`.
    Man(man::ManArgs),
}

pub fn main() -> ExitCode {
    // Behave like a Unix tool when the reader of stdout goes away (`packline gen | head`).
    // (libc, not signal-hook: this restores the default disposition, which signal-hook, a crate
    // for installing handlers, does not offer.)
    // SAFETY: called first thing, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    use clap::FromArgMatches;
    let cli = Cli::from_arg_matches(&command().get_matches()).unwrap_or_else(|e| e.exit());
    match run(cli) {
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
        Command::Site(a) => site::exec(a),
        Command::Replay(a) => replay::exec(a),
        Command::Run(a) => run::exec(a),
        Command::Eval(a) => eval::exec(a),
        Command::Train(a) => train::exec(a),
        Command::Fit(a) => fit::exec(a),
        Command::Average(a) => average::exec(a),
        Command::Inspect(a) => inspect::exec(a),
        Command::Gen(a) => generate::exec(a),
        Command::Check(a) => check::exec(a),
        Command::Layout(a) => layout::exec(a),
        Command::AbSim(a) => ab_sim::exec(a),
        Command::Completions(a) => completions::exec(a),
        Command::Man(a) => man::exec(a),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every example in every command's help parses as it is written (up to a redirect, and
    /// before the two or more spaces that start its comment).
    #[test]
    fn every_example_in_the_help_parses() {
        let cli = command();
        let mut checked = 0;
        for sub in cli.get_subcommands() {
            let Some(help) = sub.get_after_help() else {
                continue;
            };
            let help = help.to_string();
            for line in help.lines().filter(|l| l.starts_with("  packline")) {
                let cmd = line.trim().split("   ").next().unwrap();
                let cmd = cmd.split(" > ").next().unwrap();
                let words: Vec<&str> = cmd.split_whitespace().collect();
                if let Err(e) = Cli::try_parse_from(&words) {
                    panic!("`{cmd}` in `{}`'s help does not parse: {e}", sub.get_name());
                }
                checked += 1;
            }
        }
        assert!(checked >= 20, "{checked} examples");
    }
}

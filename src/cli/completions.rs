//! `packline completions SHELL`: shell completions, generated from the clap definition (so they
//! list every command, flag and planner name).

use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;

#[derive(Args)]
pub(crate) struct CompletionsArgs {
    /// The shell: bash, zsh, fish, elvish or powershell.
    pub(crate) shell: clap_complete::Shell,
}

/// Writes the completion script for the shell to stdout
/// (e.g. `packline completions bash > ~/.local/share/bash-completion/completions/packline`).
pub(crate) fn exec(a: CompletionsArgs) -> Result<ExitCode> {
    let mut cmd = super::command();
    // Into memory first: clap_complete panics on a write that fails.
    let mut script = Vec::new();
    clap_complete::generate(a.shell, &mut cmd, "packline", &mut script);
    super::stdout::print(&String::from_utf8(script).context("the completions are not UTF-8")?)
        .context("writing the completions")?;
    Ok(ExitCode::SUCCESS)
}

//! `packline average`: the weight mean of models fine-tuned from one (a model soup).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;

#[derive(Args)]
pub(crate) struct AverageArgs {
    /// The models (`packline-model/1` files).
    #[arg(required = true, num_args = 2..)]
    pub(crate) models: Vec<PathBuf>,
    /// Where to write the average.
    #[arg(long)]
    pub(crate) out: PathBuf,
}

pub(crate) fn exec(a: AverageArgs) -> Result<ExitCode> {
    average(&a.models, &a.out)
}

fn average(paths: &[PathBuf], out: &Path) -> Result<ExitCode> {
    let models = paths
        .iter()
        .map(|p| packline::policy::Model::load(p))
        .collect::<Result<Vec<_>, _>>()?;
    let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    let mut soup = packline::policy::Model::average(&models, &names)?;
    soup.provenance.command = std::env::args().collect::<Vec<_>>().join(" ");
    soup.save(out)
        .with_context(|| format!("writing {}", out.display()))?;
    println!(
        "wrote {} (the mean of {} models' weights)",
        out.display(),
        models.len()
    );
    Ok(ExitCode::SUCCESS)
}

//! The training curve, kept in memory and written as CSV as it grows.

use std::io::Write;
use std::path::PathBuf;

/// A row of the training curve.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveRow {
    pub phase: &'static str,
    pub update: u64,
    pub elapsed_s: f64,
    pub train_utilization: f64,
    pub entropy: f64,
    pub policy_loss: f64,
    pub value_loss: f64,
    /// Validation utilization, when measured at this update.
    pub validation: Option<f64>,
}

pub(super) struct Curve {
    pub(super) rows: Vec<CurveRow>,
    pub(super) file: Option<std::io::BufWriter<std::fs::File>>,
}

impl Curve {
    pub(super) fn new(path: &Option<PathBuf>) -> std::io::Result<Self> {
        let file = match path {
            Some(p) => {
                let mut f = std::io::BufWriter::new(std::fs::File::create(p)?);
                writeln!(
                    f,
                    "phase,update,elapsed_s,train_utilization,entropy,policy_loss,value_loss,validation_utilization"
                )?;
                Some(f)
            }
            None => None,
        };
        Ok(Curve {
            rows: Vec::new(),
            file,
        })
    }

    pub(super) fn push(&mut self, r: CurveRow) -> std::io::Result<()> {
        if let Some(f) = &mut self.file {
            writeln!(
                f,
                "{},{},{:.2},{:.5},{:.5},{:.6},{:.6},{}",
                r.phase,
                r.update,
                r.elapsed_s,
                r.train_utilization,
                r.entropy,
                r.policy_loss,
                r.value_loss,
                r.validation.map(|v| format!("{v:.5}")).unwrap_or_default()
            )?;
            f.flush()?;
        }
        self.rows.push(r);
        Ok(())
    }
}

//! The tensor registry: every tensor's name, shape, offset in the flat parameter vector and
//! initialisation, and the model file's named tensors made from it and read back into it.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How a tensor is initialised.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Init {
    /// Uniform in ±√(6 / (fan_in + fan_out)) (Glorot).
    Glorot,
    Zeros,
    Ones,
}

/// One tensor of the flat parameter vector.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TensorSpec {
    pub name: String,
    pub offset: usize,
    pub rows: usize,
    pub cols: usize,
    pub init: Init,
}

/// Why a set of named tensors does not fit a network.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TensorError {
    #[error("tensor `{0}` is missing")]
    Missing(String),
    #[error("tensor `{name}` has shape {got:?} ({values} values), expected [{rows}, {cols}]")]
    Shape {
        name: String,
        got: [usize; 2],
        values: usize,
        rows: usize,
        cols: usize,
    },
    #[error("tensor `{0}` holds a value that is not finite")]
    NotFinite(String),
}

/// Named tensors as the model file holds them: (name, [rows, cols], row-major values).
pub type NamedTensors = Vec<(String, [usize; 2], Vec<f32>)>;

/// The registry of a network's tensors: each block takes its tensors here, in order, and gets
/// their offsets into the flat parameter vector.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Shapes {
    pub tensors: Vec<TensorSpec>,
    pub total: usize,
}

impl Shapes {
    /// Takes a `rows × cols` tensor; returns its offset.
    pub fn take(&mut self, name: impl Into<String>, rows: usize, cols: usize, init: Init) -> usize {
        let offset = self.total;
        self.total += rows * cols;
        self.tensors.push(TensorSpec {
            name: name.into(),
            offset,
            rows,
            cols,
            init,
        });
        offset
    }

    /// The ranges of `params` that the tensors named `prefix…` occupy (e.g. `critic.`: the
    /// critic's own head, which a critic refit trains with every other tensor frozen).
    pub fn ranges(&self, prefix: &str) -> Vec<std::ops::Range<usize>> {
        self.tensors
            .iter()
            .filter(|t| t.name.starts_with(prefix))
            .map(|t| t.offset..t.offset + t.rows * t.cols)
            .collect()
    }

    /// Fresh parameters from `seed`.
    pub fn init(&self, seed: u64) -> Vec<f32> {
        let mut params = vec![0.0f32; self.total];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for t in &self.tensors {
            let slot = &mut params[t.offset..t.offset + t.rows * t.cols];
            match t.init {
                Init::Zeros => {}
                Init::Ones => slot.fill(1.0),
                Init::Glorot => {
                    let lim = (6.0 / (t.rows + t.cols) as f32).sqrt();
                    for p in slot {
                        *p = rng.gen_range(-lim..lim);
                    }
                }
            }
        }
        params
    }

    /// The tensors of `params`, named, for the model file.
    pub fn named(&self, params: &[f32]) -> NamedTensors {
        self.tensors
            .iter()
            .map(|t| {
                let n = t.rows * t.cols;
                (
                    t.name.clone(),
                    [t.rows, t.cols],
                    params[t.offset..t.offset + n].to_vec(),
                )
            })
            .collect()
    }

    /// Parameters from named tensors: every tensor present, with its shape, every value finite.
    pub fn from_named(
        &self,
        tensors: &[(String, [usize; 2], Vec<f32>)],
    ) -> Result<Vec<f32>, TensorError> {
        let mut params = vec![0.0f32; self.total];
        for t in &self.tensors {
            let (r, c) = (t.rows, t.cols);
            let found = tensors
                .iter()
                .find(|x| x.0 == t.name)
                .ok_or_else(|| TensorError::Missing(t.name.clone()))?;
            if found.1 != [r, c] || found.2.len() != r * c {
                return Err(TensorError::Shape {
                    name: t.name.clone(),
                    got: found.1,
                    values: found.2.len(),
                    rows: r,
                    cols: c,
                });
            }
            if found.2.iter().any(|v| !v.is_finite()) {
                return Err(TensorError::NotFinite(t.name.clone()));
            }
            params[t.offset..t.offset + r * c].copy_from_slice(&found.2);
        }
        Ok(params)
    }
}

/// Checks one size of a network's configuration (both backbones'; here, beside the blocks they
/// are built of, so that the networks need not import the model file's module): `Err("name`: what")` when out of range.
pub(crate) fn check_size(name: &str, v: usize, lo: usize, hi: usize) -> Result<(), String> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(format!("{name}`: {v} is out of range ({lo} to {hi})"))
    }
}

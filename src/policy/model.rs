//! A trained model: the network, the conditions it was trained under, and the item-type table of
//! its training data (the planner's familiarity table).
//!
//! File format (JSON, `packline-model/1`):
//! `{"format": "packline-model/1", "backbone": "pct" | "gopt", "config": {...},
//!   "bin": [L, W, H], "setting", "stability", "item_types": {...}, "provenance": {...},
//!   "tensors": [{"name", "shape": [rows, cols], "data": [...]}, ...]}`.
//! Tensors are row-major; `x·W` is how every weight is applied. `config` is the backbone's:
//! `{d, hidden, max_boxes, extra_items}` for `pct` (the default when `backbone` is absent, as in
//! the files written before GOPT), `{d, hidden, layers, max_ems}` for `gopt`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::backbone::{BackboneKind, Network, NetworkConfig};
use super::gopt::{GoptConfig, GoptNet};
use super::net::{Net, NetConfig};
use crate::data::ItemTypes;
use crate::packing::{Bin, Placement};
use crate::parcel::Parcel;

pub const FORMAT: &str = "packline-model/1";

/// How a model came to be.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The command line that trained it.
    pub command: String,
    pub seed: u64,
    pub updates: u64,
    pub wall_s: f64,
    /// Mean utilization of the greedy policy on the fixed validation episodes.
    pub validation_utilization: f64,
}

#[derive(Serialize, Deserialize)]
struct Tensor {
    name: String,
    shape: [usize; 2],
    data: Vec<f32>,
}

#[derive(Serialize, Deserialize)]
struct ModelFile {
    format: String,
    #[serde(default)]
    backbone: BackboneKind,
    config: serde_json::Value,
    bin: [u16; 3],
    setting: String,
    stability: String,
    item_types: ItemTypes,
    #[serde(default)]
    provenance: Provenance,
    tensors: Vec<Tensor>,
}

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read; the cause is the `source`.
    #[error("{file}")]
    Open {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// The file is not a packline model's JSON; the cause is the `source`.
    #[error("{file}: not a packline model")]
    Json {
        file: String,
        #[source]
        source: serde_json::Error,
    },
    /// Field `config` does not describe a network of the file's backbone.
    #[error("{file}: field `config`")]
    Config {
        file: String,
        #[source]
        source: serde_json::Error,
    },
    /// The tensors do not match the configuration (a missing name, a wrong shape).
    #[error("{file}")]
    Tensors {
        file: String,
        #[source]
        source: super::blocks::TensorError,
    },
    #[error("{file}: {message}")]
    Bad { file: String, message: String },
}

/// Why a run has no model at hand. Planners that need one refuse to start, with this as the
/// cause (`#[source]`) of their error.
#[derive(Debug, thiserror::Error)]
pub enum NoModel {
    /// It could not be loaded.
    #[error(transparent)]
    Load(#[from] ModelError),
    /// It was trained for another bin, and the run did not pass `--allow-other-bin`.
    #[error(
        "{name} was trained for a {}x{}x{} bin, and this run packs a {bin} one; pass --allow-other-bin to use it anyway",
        trained[0], trained[1], trained[2]
    )]
    OtherBin {
        name: String,
        trained: [u16; 3],
        bin: String,
    },
}

/// A model, or why there is none. `Arc` on both sides: one load serves every planner and line,
/// and each that needs the model and has none reports the same cause.
pub type ModelSlot = Result<std::sync::Arc<Model>, std::sync::Arc<NoModel>>;

/// The learned production policy P(a|s) and critic V(s).
#[derive(Clone, Debug)]
pub struct Model {
    pub net: Network,
    pub bin: [u16; 3],
    pub setting: String,
    pub stability: String,
    pub item_types: ItemTypes,
    pub provenance: Provenance,
}

/// The format of a model set: a prior and the critics that value its searches' plan ends, each
/// its own model file. `--model SET` takes one, so a prior ships with the critics fitted to its
/// search (as the compiled-in model ships with `models/search-critic*.json`).
pub const SET_FORMAT: &str = "packline-model-set/1";

/// A model set's file: paths relative to the set's own folder. Besides its critics, a set may
/// carry the settings its search was measured with, which a command then runs where it names
/// none: the trials per decision, the GOPT prior of `gopt` and `mpc-gopt`, and the plan end.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SetFile {
    format: String,
    prior: PathBuf,
    /// The critics whose mean values the plans' ends; none: the prior's own critic.
    #[serde(default)]
    critics: Vec<PathBuf>,
    /// Trials per decision the set's search runs when a command names no budget: the count its
    /// critics were measured at for the line's time (`--trials` and `--budget-ms` override it).
    #[serde(default)]
    trials: Option<u32>,
    /// The GOPT prior of `gopt` and `mpc-gopt` (`--gopt-model` overrides it).
    #[serde(default)]
    gopt: Option<PathBuf>,
    /// How the searches value a plan's end: an object with any of the plan end's settings
    /// (`plan_end`, `forecast`, `mix_samples`, `end_moves`, as the flags of those names), read
    /// by the planner (`PlanEndOptions::with_fields`); each flag given overrides its field.
    #[serde(default)]
    plan_end: Option<serde_json::Value>,
    /// λ, the wasted-space penalty's weight, of the set's MPC searches (`--lambda` overrides it).
    #[serde(default)]
    lambda: Option<f64>,
}

/// The most trials per decision that `--trials` or a model set may ask for.
pub const MAX_TRIALS: u32 = 1_000_000;

/// What `--model FILE` names: a model, or a model set's prior with its critics.
#[derive(Clone, Debug)]
pub struct Loaded {
    pub prior: Model,
    /// The set's critics with their files as given in the set (empty for a model file).
    pub critics: Vec<(String, Model)>,
    /// The set's trials per decision where no budget is named (`None` for a model file, or a
    /// set that leaves it to the search's default).
    pub trials: Option<u32>,
    /// The set's GOPT prior, with its file as given in the set.
    pub gopt: Option<(String, Model)>,
    /// The set's plan end as written (an object of the plan end's settings), for the planner
    /// to read; `None` where the set leaves it to the default.
    pub plan_end: Option<serde_json::Value>,
    /// The set's λ for the MPC searches, where it names one.
    pub lambda: Option<f64>,
}

/// A model's or a set's file as text, with its name for errors.
fn read(path: &Path) -> Result<(String, String), ModelError> {
    let name = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((text, name)),
        Err(source) => Err(ModelError::Open { file: name, source }),
    }
}

/// The default model, compiled into the binary.
pub const DEFAULT_MODEL: &str = include_str!("../../models/default.json");

/// The default GOPT model (trained on the i.i.d. jd-like stream, as `default.json`), compiled
/// into the binary: planners `gopt` and `mpc-gopt` use it without `--gopt-model`.
pub const DEFAULT_GOPT_MODEL: Option<&str> = Some(include_str!("../../models/gopt-default.json"));

/// The compiled-in model set, a run's models without `--model`: `default.json` as the prior,
/// the critics whose mean values its searches' plan ends, and the trials and plan end the
/// line's default search runs with (`models/README.md`, docs/lab/2026-12-24-results.md). Its critics are three
/// seeds (13, 14, 15) of the whole of `default.json`'s network refitted on the returns of the
/// search's own episodes drawn in runs (`train --fit-critic --critic-backbone`): a departure from
/// the paper, whose V is the prior's own critic (`--own-critic`; docs/lab/2026-12-24-results.md, "Stop 41").
pub const DEFAULT_SET: &str = include_str!("../../models/default-set.json");

/// Opens a file a model set names (as it names it): the model, and the name a report gives it.
type OpenFile<'a> = dyn Fn(&Path) -> Result<(Model, String), ModelError> + 'a;

/// The model files [`DEFAULT_SET`] names, compiled into the binary, by their names in the
/// repository.
const COMPILED_MODELS: [(&str, &str); 4] = [
    ("models/default.json", DEFAULT_MODEL),
    (
        "models/search-critic.json",
        include_str!("../../models/search-critic.json"),
    ),
    (
        "models/search-critic-s14.json",
        include_str!("../../models/search-critic-s14.json"),
    ),
    (
        "models/search-critic-s15.json",
        include_str!("../../models/search-critic-s15.json"),
    ),
];

impl Model {
    /// The weight average of `models` (a "model soup"): runs fine-tuned from one model stay near
    /// one another, and the mean of their weights sits between their swings. All must share the
    /// network configuration, bin, setting, stability rule and item-type table; `names` name them
    /// in errors.
    pub fn average(models: &[Model], names: &[String]) -> Result<Model, ModelError> {
        let first = models.first().ok_or_else(|| ModelError::Bad {
            file: "(none)".into(),
            message: "no models to average".into(),
        })?;
        for (m, name) in models.iter().zip(names).skip(1) {
            let differs = if m.net.config() != first.net.config() {
                Some("network configuration")
            } else if m.bin != first.bin {
                Some("bin")
            } else if m.setting != first.setting {
                Some("setting")
            } else if m.stability != first.stability {
                Some("stability rule")
            } else if m.item_types != first.item_types {
                Some("item-type table (training data)")
            } else {
                None
            };
            if let Some(what) = differs {
                return Err(ModelError::Bad {
                    file: name.clone(),
                    message: format!(
                        "its {what} differs from {}'s; only models fine-tuned from one another can be averaged",
                        names[0]
                    ),
                });
            }
        }
        let mut out = first.clone();
        let k = models.len() as f64;
        for (i, p) in out.net.params_mut().iter_mut().enumerate() {
            *p = (models.iter().map(|m| m.net.params()[i] as f64).sum::<f64>() / k) as f32;
        }
        out.provenance.updates = models.iter().map(|m| m.provenance.updates).sum();
        out.provenance.wall_s = models.iter().map(|m| m.provenance.wall_s).sum();
        out.provenance.validation_utilization = 0.0;
        Ok(out)
    }

    pub fn to_json(&self) -> String {
        let config = match self.net.config() {
            NetworkConfig::Pct(c) => serde_json::to_value(c),
            NetworkConfig::Gopt(c) => serde_json::to_value(c),
        }
        .expect("a configuration serialises");
        let file = ModelFile {
            format: FORMAT.to_string(),
            backbone: self.net.kind(),
            config,
            bin: self.bin,
            setting: self.setting.clone(),
            stability: self.stability.clone(),
            item_types: self.item_types.clone(),
            provenance: self.provenance.clone(),
            tensors: self
                .net
                .named()
                .into_iter()
                .map(|(name, shape, data)| Tensor { name, shape, data })
                .collect(),
        };
        serde_json::to_string(&file).expect("a model serialises")
    }

    pub fn from_json(text: &str, file: &str) -> Result<Self, ModelError> {
        let bad = |message: String| ModelError::Bad {
            file: file.to_string(),
            message,
        };
        let f: ModelFile = serde_json::from_str(text).map_err(|source| ModelError::Json {
            file: file.to_string(),
            source,
        })?;
        if f.format != FORMAT {
            return Err(bad(format!("format `{}`, expected `{FORMAT}`", f.format)));
        }
        let tensors: Vec<(String, [usize; 2], Vec<f32>)> = f
            .tensors
            .into_iter()
            .map(|t| (t.name, t.shape, t.data))
            .collect();
        if f.item_types.bucket == 0 {
            return Err(bad(
                "field `item_types.bucket`: 0 is out of range: a bucket is at least 1 grid cell wide"
                    .into(),
            ));
        }
        if f.bin.contains(&0) {
            return Err(bad(format!("field `bin`: {:?} has a zero edge", f.bin)));
        }
        let config_error = |source| ModelError::Config {
            file: file.to_string(),
            source,
        };
        let tensor_error = |source| ModelError::Tensors {
            file: file.to_string(),
            source,
        };
        let net: Network = match f.backbone {
            BackboneKind::Pct => {
                let cfg: NetConfig = serde_json::from_value(f.config).map_err(config_error)?;
                cfg.check().map_err(|e| bad(format!("field `config.{e}")))?;
                Net::from_named(cfg, &tensors).map_err(tensor_error)?.into()
            }
            BackboneKind::Gopt => {
                let cfg: GoptConfig = serde_json::from_value(f.config).map_err(config_error)?;
                cfg.check().map_err(|e| bad(format!("field `config.{e}")))?;
                GoptNet::from_named(cfg, &tensors)
                    .map_err(tensor_error)?
                    .into()
            }
        };
        Ok(Model {
            net,
            bin: f.bin,
            setting: f.setting,
            stability: f.stability,
            item_types: f.item_types,
            provenance: f.provenance,
        })
    }

    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let (text, name) = read(path)?;
        Self::from_json(&text, &name)
    }

    /// A model file, or a model set ([`SET_FORMAT`]): its prior and its critics, each loaded
    /// from a path relative to the set's folder and checked to be for the prior's bin.
    pub fn load_any(path: &Path) -> Result<Loaded, ModelError> {
        let (text, name) = read(path)?;
        #[derive(Deserialize)]
        struct Format {
            format: Option<String>,
        }
        let is_set = serde_json::from_str::<Format>(&text)
            .ok()
            .and_then(|f| f.format)
            .is_some_and(|f| f == SET_FORMAT);
        if !is_set {
            let prior = Self::from_json(&text, &name)?;
            return Ok(Loaded {
                prior,
                critics: Vec::new(),
                trials: None,
                gopt: None,
                plan_end: None,
                lambda: None,
            });
        }
        let dir = path.parent().unwrap_or(Path::new(""));
        Self::read_set(&text, &name, &|file| {
            let at = dir.join(file);
            Ok((Self::load(&at)?, at.display().to_string()))
        })
    }

    /// The compiled-in model set ([`DEFAULT_SET`]): the model of a run without `--model`, with
    /// the critics and the search settings that go with it, each file taken from the build.
    pub fn default_set() -> Result<Loaded, ModelError> {
        Self::read_set(
            DEFAULT_SET,
            "models/default-set.json (compiled in)",
            &|file| {
                let name = format!("models/{}", file.display());
                match COMPILED_MODELS.iter().find(|(f, _)| *f == name) {
                    Some((_, text)) => Ok((
                        Self::from_json(text, &format!("{name} (compiled in)"))?,
                        name,
                    )),
                    None => Err(ModelError::Bad {
                        file: "models/default-set.json (compiled in)".into(),
                        message: format!("names {name}, which is not compiled into this build"),
                    }),
                }
            },
        )
    }

    /// The trials per decision the compiled-in set ([`DEFAULT_SET`]) carries, read without
    /// its models (for the help).
    pub fn default_set_trials() -> Option<u32> {
        let set: SetFile = serde_json::from_str(DEFAULT_SET).ok()?;
        set.trials
    }

    /// A model set's text (`name` for errors), its files opened by `open`.
    fn read_set(text: &str, name: &str, open: &OpenFile<'_>) -> Result<Loaded, ModelError> {
        let bad = |message: String| ModelError::Bad {
            file: name.to_string(),
            message,
        };
        let set: SetFile = serde_json::from_str(text).map_err(|source| ModelError::Json {
            file: name.to_string(),
            source,
        })?;
        if set.format != SET_FORMAT {
            return Err(bad(format!(
                "field `format`: {:?}, not {SET_FORMAT:?}",
                set.format
            )));
        }
        if let Some(l) = set.lambda
            && !(l.is_finite() && (0.0..=100.0).contains(&l))
        {
            return Err(bad(format!("field `lambda`: {l}; λ is 0 to 100")));
        }
        if set.critics.is_empty()
            && set.trials.is_none()
            && set.gopt.is_none()
            && set.plan_end.is_none()
            && set.lambda.is_none()
        {
            return Err(bad(
                "field `critics`: empty or missing, and the set names no `trials`, `gopt`, `plan_end` or `lambda`; a prior alone is its model file".into(),
            ));
        }
        if let Some(t) = set.trials
            && !(1..=MAX_TRIALS).contains(&t)
        {
            return Err(bad(format!(
                "field `trials`: {t}; trials per decision are 1 to {MAX_TRIALS}"
            )));
        }
        let (prior, _) = open(&set.prior)?;
        let mut critics = Vec::new();
        for (k, c) in set.critics.iter().enumerate() {
            let (m, file) = open(c)?;
            if m.bin != prior.bin {
                return Err(bad(format!(
                    "field `critics[{k}]`: {} was trained for a {:?} bin, the prior `{}` for {:?}",
                    c.display(),
                    m.bin,
                    set.prior.display(),
                    prior.bin
                )));
            }
            critics.push((file, m));
        }
        let gopt = match &set.gopt {
            Some(g) => {
                let (m, file) = open(g)?;
                if m.net.kind() != BackboneKind::Gopt {
                    return Err(bad(format!(
                        "field `gopt`: {} is a {} network, not GOPT's",
                        g.display(),
                        m.net.kind()
                    )));
                }
                Some((file, m))
            }
            None => None,
        };
        Ok(Loaded {
            prior,
            critics,
            trials: set.trials,
            gopt,
            plan_end: set.plan_end,
            lambda: set.lambda,
        })
    }

    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        let tmp = path.with_extension("json.tmp");
        std::fs::write(&tmp, self.to_json())?;
        std::fs::rename(tmp, path)
    }

    /// The compiled-in default model.
    pub fn default_model() -> Result<Self, ModelError> {
        Self::from_json(DEFAULT_MODEL, "models/default.json (compiled in)")
    }

    /// The compiled-in GOPT model (`gopt`, `mpc-gopt`), when this build carries one.
    pub fn default_gopt_model() -> Result<Self, ModelError> {
        match DEFAULT_GOPT_MODEL {
            Some(text) => Self::from_json(text, "models/gopt-default.json (compiled in)"),
            None => Err(ModelError::Bad {
                file: "models/gopt-default.json".into(),
                message: "not compiled into this build; pass --gopt-model FILE".into(),
            }),
        }
    }

    /// A short content hash (FNV-1a over the parameters), for logs.
    pub fn hash(&self) -> String {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for p in self.net.params() {
            for b in p.to_le_bytes() {
                h ^= b as u64;
                h = h.wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
        format!("{h:016x}")
    }

    /// P(a|s) over `cands` for `queue[0]`.
    pub fn policy(&self, bin: &Bin, cands: &[Placement], queue: &[Parcel]) -> Vec<f32> {
        self.net.policy(bin, cands, queue)
    }

    /// V(B): the utilization the critic expects still to be gained in this bin.
    pub fn value(&self, bin: &Bin) -> f32 {
        self.net.value(bin)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_json() -> serde_json::Value {
        serde_json::from_str(DEFAULT_MODEL).unwrap()
    }

    #[test]
    fn a_bad_model_file_is_refused_by_field_before_anything_is_allocated() {
        let mut v = default_json();
        v["item_types"]["bucket"] = 0.into();
        let e = Model::from_json(&v.to_string(), "m.json")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("m.json: field `item_types.bucket`"), "{e}");
        for (field, value) in [("d", 1u64 << 40), ("hidden", 0), ("max_boxes", 1 << 30)] {
            let mut v = default_json();
            v["config"][field] = value.into();
            let e = Model::from_json(&v.to_string(), "m.json")
                .unwrap_err()
                .to_string();
            assert!(e.contains(&format!("field `config.{field}`")), "{e}");
            assert!(e.contains("out of range"), "{e}");
        }
        let mut v = default_json();
        v["bin"] = serde_json::json!([0, 80, 160]);
        assert!(Model::from_json(&v.to_string(), "m.json").is_err());
    }

    #[test]
    fn averaging_takes_the_mean_of_the_weights_and_refuses_unrelated_models() {
        let a = Model::default_model().unwrap();
        let mut b = a.clone();
        for (i, p) in b.net.params_mut().iter_mut().enumerate() {
            *p += if i % 2 == 0 { 0.5 } else { -0.25 };
        }
        let names = vec!["a.json".to_string(), "b.json".to_string()];
        let soup = Model::average(&[a.clone(), b.clone()], &names).unwrap();
        for (i, ((s, x), y)) in soup
            .net
            .params()
            .iter()
            .zip(a.net.params())
            .zip(b.net.params())
            .enumerate()
        {
            assert!((s - (x + y) / 2.0).abs() < 1e-6, "parameter {i}");
        }
        assert_eq!(soup.item_types, a.item_types);
        let mut other = a.clone();
        other.bin = [10, 10, 10];
        let err = Model::average(&[a, other], &names).unwrap_err().to_string();
        assert!(err.starts_with("b.json: its bin differs"), "{err}");
        assert!(Model::average(&[], &[]).is_err());
    }

    #[test]
    fn the_compiled_in_set_is_the_repositorys_default_set_file_read_from_the_build() {
        let built = Model::default_set().unwrap();
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/default-set.json");
        let file = Model::load_any(&path).unwrap();
        assert_eq!(built.prior.net.params(), file.prior.net.params());
        assert_eq!(
            built.prior.net.params(),
            Model::default_model().unwrap().net.params()
        );
        let names: Vec<&str> = built.critics.iter().map(|(f, _)| f.as_str()).collect();
        assert_eq!(
            names,
            [
                "models/search-critic.json",
                "models/search-critic-s14.json",
                "models/search-critic-s15.json"
            ]
        );
        assert_eq!(built.critics.len(), file.critics.len());
        for ((_, a), (_, b)) in built.critics.iter().zip(&file.critics) {
            assert_eq!(a.bin, built.prior.bin);
            assert_eq!(a.net.params(), b.net.params());
        }
        assert_eq!(built.trials, file.trials);
        assert_eq!(built.plan_end, file.plan_end);
        assert!(built.gopt.is_none() && file.gopt.is_none());
    }
}

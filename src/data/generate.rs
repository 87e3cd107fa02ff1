//! Synthetic parcel streams: `packline gen --preset NAME --n K --seed S`.

use std::io::Write;
use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::csv_read::DataError;
#[cfg(test)]
use super::csv_read::ReadOptions;
use crate::parcel::{Dims, Parcel};

/// The generator presets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preset {
    /// The paper's JD ranges (length 16–58, width 12–40, height 4–48 cm) as batches from several
    /// warehouse size profiles, so short-term shifts happen like trucks unloading.
    JdLike,
    /// PCT's discrete benchmark: edges uniform in 1..=5, for a 10×10×10 bin.
    PctDiscrete,
    /// Zhao et al. 2021's random sequences: edges uniform in 2..=5, for a 10×10×10 bin.
    ZhaoRs,
    /// Bischoff–Ratcliff instances as warehouse batches, scaled by 0.5 to the cage.
    Br,
}

impl Preset {
    pub const NAMES: &'static str = "jd-like, pct-discrete, zhao-rs, br";
}

impl std::str::FromStr for Preset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "jd-like" => Ok(Preset::JdLike),
            "pct-discrete" => Ok(Preset::PctDiscrete),
            "zhao-rs" => Ok(Preset::ZhaoRs),
            "br" => Ok(Preset::Br),
            _ => Err(format!(
                "unknown preset `{s}`; expected one of: {}",
                Preset::NAMES
            )),
        }
    }
}

#[derive(Clone, Debug)]
pub struct GenOptions {
    pub n: usize,
    pub seed: u64,
    /// Draw every parcel independently from the long-term mixture (a training pool).
    pub iid: bool,
    /// The Bischoff–Ratcliff instance file, for the `br` preset.
    /// The published Bischoff–Ratcliff table for `br` (default: the classes generated in the
    /// crate, [`super::br`]).
    pub br_file: Option<PathBuf>,
}

impl Default for GenOptions {
    fn default() -> Self {
        GenOptions {
            n: 1000,
            seed: 0,
            iid: false,
            br_file: None,
        }
    }
}

/// A warehouse size profile of the `jd-like` preset: ranges in cm, share of the long-term mix.
struct Profile {
    name: &'static str,
    l: (u16, u16),
    w: (u16, u16),
    h: (u16, u16),
    share: f64,
}

const PROFILES: [Profile; 4] = [
    Profile {
        name: "small-boxes",
        l: (16, 32),
        w: (12, 26),
        h: (8, 22),
        share: 0.40,
    },
    Profile {
        name: "flat-apparel",
        l: (28, 58),
        w: (22, 40),
        h: (4, 10),
        share: 0.20,
    },
    Profile {
        name: "big-cartons",
        l: (40, 58),
        w: (30, 40),
        h: (28, 48),
        share: 0.10,
    },
    Profile {
        name: "mixed",
        l: (16, 58),
        w: (12, 40),
        h: (4, 48),
        share: 0.30,
    },
];

/// Number of SKUs (distinct sizes) each warehouse profile carries.
const SKUS_PER_PROFILE: usize = 40;
/// The SKU catalogue is fixed, so every seed draws from the same long-term distribution.
const CATALOGUE_SEED: u64 = 0x5eed_ca7a_10c0;

struct Catalogue {
    /// Per profile: SKU sizes and cumulative popularity (Zipf-like, s = 1).
    skus: Vec<Vec<Dims>>,
    cumulative: Vec<Vec<f64>>,
}

fn catalogue() -> Catalogue {
    let mut rng = ChaCha8Rng::seed_from_u64(CATALOGUE_SEED);
    let mut skus = Vec::new();
    let mut cumulative = Vec::new();
    for p in &PROFILES {
        let mut list = Vec::with_capacity(SKUS_PER_PROFILE);
        for _ in 0..SKUS_PER_PROFILE {
            let mut l = rng.gen_range(p.l.0..=p.l.1);
            let mut w = rng.gen_range(p.w.0..=p.w.1);
            if w > l {
                std::mem::swap(&mut l, &mut w);
            }
            let (l, w) = (l.clamp(16, 58), w.clamp(12, 40));
            list.push(Dims::new(l, w, rng.gen_range(p.h.0..=p.h.1)));
        }
        let weights: Vec<f64> = (1..=SKUS_PER_PROFILE).map(|k| 1.0 / k as f64).collect();
        cumulative.push(cumulate(&weights));
        skus.push(list);
    }
    Catalogue { skus, cumulative }
}

fn cumulate(weights: &[f64]) -> Vec<f64> {
    let total: f64 = weights.iter().sum();
    let mut acc = 0.0;
    weights
        .iter()
        .map(|w| {
            acc += w / total;
            acc
        })
        .collect()
}

fn pick(rng: &mut ChaCha8Rng, cumulative: &[f64]) -> usize {
    let u: f64 = rng.r#gen();
    cumulative
        .partition_point(|&c| c < u)
        .min(cumulative.len() - 1)
}

/// Generates a stream of `opts.n` parcels.
pub fn generate(preset: Preset, opts: &GenOptions) -> Result<Vec<Parcel>, DataError> {
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut out: Vec<Parcel> = Vec::with_capacity(opts.n);
    let push = |out: &mut Vec<Parcel>, dims: Dims, batch: String| {
        let mut p = Parcel::new(out.len() as u32, dims);
        p.batch = Some(batch);
        out.push(p);
    };
    match preset {
        Preset::PctDiscrete | Preset::ZhaoRs => {
            let lo = if preset == Preset::PctDiscrete { 1 } else { 2 };
            while out.len() < opts.n {
                let d = Dims::new(
                    rng.gen_range(lo..=5),
                    rng.gen_range(lo..=5),
                    rng.gen_range(lo..=5),
                );
                let batch = format!("seq{}", out.len() / 150);
                push(&mut out, d, batch);
            }
        }
        Preset::JdLike => {
            let cat = catalogue();
            let shares = cumulate(&PROFILES.iter().map(|p| p.share).collect::<Vec<_>>());
            let mut batch_no = 0;
            while out.len() < opts.n {
                if opts.iid {
                    let w = pick(&mut rng, &shares);
                    let d = cat.skus[w][pick(&mut rng, &cat.cumulative[w])];
                    push(&mut out, d, format!("iid-{}", PROFILES[w].name));
                    continue;
                }
                // One truck: one warehouse, a random length, SKUs in runs of identical cases.
                let w = pick(&mut rng, &shares);
                let len = rng.gen_range(20..=150);
                let name = format!("b{batch_no}-{}", PROFILES[w].name);
                batch_no += 1;
                let mut k = 0;
                while k < len && out.len() < opts.n {
                    let d = cat.skus[w][pick(&mut rng, &cat.cumulative[w])];
                    let run = rng.gen_range(1..=4);
                    for _ in 0..run {
                        if k < len && out.len() < opts.n {
                            push(&mut out, d, name.clone());
                            k += 1;
                        }
                    }
                }
            }
        }
        Preset::Br => {
            let instances = match &opts.br_file {
                Some(file) => br_instances(file)?,
                None => generated_br_instances(),
            };
            let mut batch_no = 0;
            while out.len() < opts.n {
                let inst = &instances[rng.gen_range(0..instances.len())];
                let len = if opts.iid { 1 } else { rng.gen_range(30..=150) };
                let cum = cumulate(&inst.types.iter().map(|t| t.qty as f64).collect::<Vec<_>>());
                let name = format!("b{batch_no}-{}-{}", inst.class, inst.instance);
                batch_no += 1;
                for _ in 0..len {
                    if out.len() >= opts.n {
                        break;
                    }
                    let t = &inst.types[pick(&mut rng, &cum)];
                    // Stand the box on one of the faces it may stand on; the longer remaining edge
                    // is the length.
                    let vertical: Vec<usize> = (0..3).filter(|&i| t.may_be_vertical[i]).collect();
                    let v = if vertical.is_empty() {
                        2
                    } else {
                        vertical[rng.gen_range(0..vertical.len())]
                    };
                    let mut rest: Vec<u16> =
                        (0..3).filter(|&i| i != v).map(|i| t.dims[i]).collect();
                    rest.sort_unstable_by(|a, b| b.cmp(a));
                    push(
                        &mut out,
                        Dims::new(rest[0], rest[1], t.dims[v]),
                        name.clone(),
                    );
                }
            }
        }
    }
    Ok(out)
}

struct BrType {
    dims: [u16; 3],
    qty: u32,
    may_be_vertical: [bool; 3],
}

struct BrInstance {
    class: String,
    instance: String,
    types: Vec<BrType>,
}

/// Half a Bischoff–Ratcliff edge (cm, for the 587 × 233 × 220 container), rounded up: the scale
/// of the 94 × 80 × 160 cage.
fn half(cm: f64) -> u16 {
    ((cm * 0.5 - 1e-9).ceil()).max(1.0) as u16
}

/// Every generated class BR0–BR15, 100 instances each, scaled by 0.5 for the cage.
fn generated_br_instances() -> Vec<BrInstance> {
    let mut out = Vec::new();
    for (class, _) in super::br::TYPES_PER_CLASS.iter().enumerate() {
        for p in 1..=super::br::INSTANCES {
            out.push(BrInstance {
                class: format!("BR{class}"),
                instance: p.to_string(),
                types: super::br::instance(class, p)
                    .into_iter()
                    .map(|t| BrType {
                        dims: t.dims.map(|x| half(x as f64)),
                        qty: t.quantity,
                        may_be_vertical: t.may_be_vertical,
                    })
                    .collect(),
            });
        }
    }
    out
}

/// Reads the Bischoff–Ratcliff file, scaling every dimension by 0.5 (rounded up) for the cage.
fn br_instances(path: &std::path::Path) -> Result<Vec<BrInstance>, DataError> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| DataError::Open {
        file: name.clone(),
        source,
    })?;
    let mut rdr = csv::Reader::from_reader(file);
    let headers: Vec<String> = rdr
        .headers()
        .map_err(|e| DataError::from_csv(&name, e))?
        .iter()
        .map(|s| s.to_ascii_lowercase())
        .collect();
    let col = |n: &str| headers.iter().position(|h| h == n);
    let need = |n: &'static str| {
        col(n).ok_or_else(|| DataError::MissingColumn {
            file: name.clone(),
            what: n,
            aliases: n,
            found: headers.join(", "),
        })
    };
    let (c_class, c_inst, c_qty) = (need("br_class")?, need("instance")?, need("quantity")?);
    let c_dims = [need("d1_cm")?, need("d2_cm")?, need("d3_cm")?];
    let c_vert = [
        col("d1_may_be_vertical"),
        col("d2_may_be_vertical"),
        col("d3_may_be_vertical"),
    ];
    let mut out: Vec<BrInstance> = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| DataError::Row {
            file: name.clone(),
            line: e.position().map(|p| p.line()).unwrap_or(0),
            message: e.to_string(),
        })?;
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        let num = |c: usize| -> Result<f64, DataError> {
            rec.get(c)
                .and_then(|s| s.trim().parse::<f64>().ok())
                .filter(|v| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| DataError::Field {
                    file: name.clone(),
                    line,
                    column: headers[c].clone(),
                    message: format!("`{}` is not a valid number", rec.get(c).unwrap_or("")),
                })
        };
        let mut dims = [0u16; 3];
        for (d, &c) in dims.iter_mut().zip(&c_dims) {
            *d = half(num(c)?);
        }
        let mut may = [true; 3];
        for (m, c) in may.iter_mut().zip(&c_vert) {
            if let Some(c) = c {
                *m = num(*c)? > 0.0;
            }
        }
        let t = BrType {
            dims,
            qty: num(c_qty)?.max(1.0) as u32,
            may_be_vertical: may,
        };
        let class = rec.get(c_class).unwrap_or("").to_string();
        let instance = rec.get(c_inst).unwrap_or("").to_string();
        match out.last_mut() {
            Some(last) if last.class == class && last.instance == instance => last.types.push(t),
            _ => out.push(BrInstance {
                class,
                instance,
                types: vec![t],
            }),
        }
    }
    if out.is_empty() {
        return Err(DataError::Empty {
            file: name,
            what: "instances",
        });
    }
    Ok(out)
}

/// Writes parcels as CSV (`id,length,width,height,batch`), readable by `read_parcels`.
pub fn write_csv<W: Write>(parcels: &[Parcel], out: W) -> std::io::Result<()> {
    let mut w = csv::Writer::from_writer(out);
    w.write_record(["id", "length", "width", "height", "batch"])?;
    for p in parcels {
        w.write_record([
            p.id.clone(),
            p.dims.l.to_string(),
            p.dims.w.to_string(),
            p.dims.h.to_string(),
            p.batch.clone().unwrap_or_default(),
        ])?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream() {
        let o = GenOptions {
            n: 500,
            seed: 7,
            ..Default::default()
        };
        let a = generate(Preset::JdLike, &o).unwrap();
        let b = generate(Preset::JdLike, &o).unwrap();
        assert_eq!(a, b);
        let c = generate(Preset::JdLike, &GenOptions { seed: 8, ..o }).unwrap();
        assert_ne!(a, c);
    }

    #[test]
    fn jd_like_stays_in_the_papers_ranges() {
        for iid in [false, true] {
            let ps = generate(
                Preset::JdLike,
                &GenOptions {
                    n: 3000,
                    seed: 1,
                    iid,
                    ..Default::default()
                },
            )
            .unwrap();
            assert_eq!(ps.len(), 3000);
            for p in &ps {
                let d = p.dims;
                assert!(
                    (16..=58).contains(&d.l) && (12..=40).contains(&d.w) && (4..=48).contains(&d.h),
                    "{d}"
                );
            }
        }
    }

    #[test]
    fn pct_edges_are_in_range() {
        let ps = generate(
            Preset::PctDiscrete,
            &GenOptions {
                n: 1000,
                seed: 3,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(ps.iter().all(|p| {
            [p.dims.l, p.dims.w, p.dims.h]
                .iter()
                .all(|e| (1..=5).contains(e))
        }));
        let zs = generate(
            Preset::ZhaoRs,
            &GenOptions {
                n: 1000,
                seed: 3,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(zs.iter().all(|p| {
            [p.dims.l, p.dims.w, p.dims.h]
                .iter()
                .all(|e| (2..=5).contains(e))
        }));
    }

    #[test]
    fn csv_round_trip() {
        let ps = generate(
            Preset::PctDiscrete,
            &GenOptions {
                n: 20,
                seed: 3,
                ..Default::default()
            },
        )
        .unwrap();
        let mut buf = Vec::new();
        write_csv(&ps, &mut buf).unwrap();
        let back =
            super::super::read_parcels_from(&buf[..], "g.csv", &ReadOptions::default()).unwrap();
        let dims: Vec<Dims> = back.parcels.iter().map(|p| p.dims).collect();
        assert_eq!(dims, ps.iter().map(|p| p.dims).collect::<Vec<_>>());
    }
}

//! Value parsers for the command line: each checks one kind of value while clap parses, so a bad
//! value is a usage error (exit 2) that names the flag and the range, never a silent clamp.

use std::ops::RangeInclusive;
use std::str::FromStr;

use packline::planner::{PlanEndOptions, PlannerKind};

/// A planner's name, one of [`PlannerKind::all`]: listed in `--help` with what each is, offered
/// by the shell completions, and a usage error naming the flag otherwise.
pub fn planner_name() -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(
        PlannerKind::all().map(|p| clap::builder::PossibleValue::new(p.name()).help(p.about())),
    )
}

/// A planner, parsed as [`planner_name`] checks it; a name that is not one suggests the
/// nearest by edits with swapped letters counted as one (`mcp` is `mpc`, not `mcts`).
pub fn planner() -> PlannerParser {
    PlannerParser
}

/// The `--planner` value parser: [`planner_name`]'s names and completions, with its own
/// suggestion.
#[derive(Clone)]
pub struct PlannerParser;

impl clap::builder::TypedValueParser for PlannerParser {
    type Value = PlannerKind;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<PlannerKind, clap::Error> {
        let text = value.to_string_lossy();
        if let Ok(p) = text.parse::<PlannerKind>() {
            return Ok(p);
        }
        let nearest = PlannerKind::all()
            .map(|p| (strsim::damerau_levenshtein(&text, p.name()), p.name()))
            .min();
        let flag = arg.map_or("--planner".to_string(), |a| a.to_string());
        let hint = match nearest {
            Some((d, name)) if d <= 2 => format!("; did you mean `{name}`?"),
            _ => String::new(),
        };
        let names: Vec<&str> = PlannerKind::all().map(|p| p.name()).collect();
        Err(cmd.clone().error(
            clap::error::ErrorKind::InvalidValue,
            format!(
                "invalid value '{text}' for '{flag}'{hint}\n  [possible values: {}]",
                names.join(", ")
            ),
        ))
    }

    fn possible_values(
        &self,
    ) -> Option<Box<dyn Iterator<Item = clap::builder::PossibleValue> + '_>> {
        Some(Box::new(PlannerKind::all().map(|p| {
            clap::builder::PossibleValue::new(p.name()).help(p.about())
        })))
    }
}

/// A theme name (`--theme`): the shipped themes and the user's
/// (`$XDG_CONFIG_HOME/packline/themes/NAME.toml`), listed when the command line is parsed, so an
/// unknown name exits 2 naming them and completions offer them. A user theme file that does not
/// parse is left out here and named by its error when the console starts.
pub fn theme() -> clap::builder::PossibleValuesParser {
    use packline::console::config;
    let user = config::user_themes().unwrap_or_default();
    clap::builder::PossibleValuesParser::new(
        config::all_themes(&user)
            .into_iter()
            .map(|t| clap::builder::PossibleValue::new(t.name)),
    )
}

/// A flag whose type parses its own names: the names listed (so an unknown one exits 2 naming
/// them, and completions offer them), then parsed by the type.
fn named<T>(names: &'static [&'static str]) -> impl clap::builder::TypedValueParser<Value = T>
where
    T: FromStr + Clone + Send + Sync + 'static,
    T::Err: std::fmt::Display,
{
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(names)
        .try_map(|s| s.parse::<T>().map_err(|e| e.to_string()))
}

/// The packing setting's names (`--setting`).
pub const SETTINGS: &[&str] = &["virtual", "realistic"];
/// The stability rules' names (`--stability`).
pub const STABILITY_RULES: &[&str] = &["support-polygon", "area-corners", "none"];
/// The stream generator's presets (`gen --preset`).
pub const PRESETS: &[&str] = &["jd-like", "pct-discrete", "zhao-rs", "br"];

pub fn setting() -> impl clap::builder::TypedValueParser<Value = packline::packing::Setting> {
    named(SETTINGS)
}

pub fn stability() -> impl clap::builder::TypedValueParser<Value = packline::packing::StabilityRule>
{
    named(STABILITY_RULES)
}

pub fn preset() -> impl clap::builder::TypedValueParser<Value = packline::data::Preset> {
    named(PRESETS)
}

/// The orientation sets (`--orientations`): 2 (horizontal rotations) or 6.
pub fn orientations() -> impl clap::builder::TypedValueParser<Value = u8> {
    named(&["2", "6"])
}

/// A colour depth (`--color`).
pub fn color() -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(["auto", "truecolor", "256", "16", "none"])
}

/// A number in `range` (inclusive), finite.
fn number_in<T>(s: &str, range: RangeInclusive<T>, what: &str) -> Result<T, String>
where
    T: FromStr + PartialOrd + Copy + std::fmt::Display,
{
    let v: T = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number ({what})"))?;
    if range.contains(&v) {
        Ok(v)
    } else {
        Err(format!(
            "{v} is out of range: {what} must be from {} to {}",
            range.start(),
            range.end()
        ))
    }
}

/// A finite f64 in `range`; NaN and infinities are refused by name.
fn real_in(s: &str, range: RangeInclusive<f64>, what: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number ({what})"))?;
    if !v.is_finite() {
        return Err(format!("{v} is not a finite number ({what})"));
    }
    if range.contains(&v) {
        Ok(v)
    } else {
        Err(format!(
            "{} is out of range: {what} must be from {} to {}",
            short(v),
            range.start(),
            range.end()
        ))
    }
}

/// `v` as written, or in exponent form when it has more digits than anyone typed (`1e308`).
fn short(v: f64) -> String {
    if v.abs() >= 1e9 {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// Above `lo` (exclusive) and at most `hi`.
fn positive_real(s: &str, hi: f64, what: &str) -> Result<f64, String> {
    let v = real_in(s, 0.0..=hi, what)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!(
            "{v} is not positive: {what} must be above 0 and at most {hi}"
        ))
    }
}

/// Milliseconds of a decision budget or deadline: above 0, at most 10 minutes.
pub fn millis(s: &str) -> Result<f64, String> {
    positive_real(s, 600_000.0, "a time in ms")
}

/// A share of a time, 0 to 1 (`serve --scan-share`).
pub fn share(s: &str) -> Result<f64, String> {
    real_in(s, 0.0..=1.0, "a share")
}

/// Seconds that may be 0 (a feed's reconnect window): at most a day.
pub fn non_negative_seconds(s: &str) -> Result<f64, String> {
    real_in(s, 0.0..=86_400.0, "a time in seconds")
}

/// Seconds (a training budget, a feed's duration): above 0, at most 30 days.
pub fn seconds(s: &str) -> Result<f64, String> {
    positive_real(s, 2_592_000.0, "a time in seconds")
}

/// Parcels per second: from 0.001 (one every 17 minutes) to 100 000.
pub fn rate(s: &str) -> Result<f64, String> {
    real_in(s, 0.001..=100_000.0, "parcels per second")
}

/// The exploration constant c.
pub fn c_puct(s: &str) -> Result<f64, String> {
    real_in(s, 0.0..=1000.0, "the exploration constant")
}

/// The wasted-space penalty's weight λ.
pub fn lambda(s: &str) -> Result<f64, String> {
    real_in(s, 0.0..=100.0, "λ")
}

/// A learning rate: above 0, at most 1.
pub fn learning_rate(s: &str) -> Result<f32, String> {
    positive_real(s, 1.0, "a learning rate").map(|v| v as f32)
}

/// The entropy bonus: 0 to 10.
pub fn entropy(s: &str) -> Result<f32, String> {
    real_in(s, 0.0..=10.0, "the entropy bonus").map(|v| v as f32)
}

/// A grid cell's edge in cm: above 0, at most 1000.
pub fn cell_cm(s: &str) -> Result<f64, String> {
    positive_real(s, 1000.0, "a cell edge in cm")
}

/// The decay of a moving average of weights: at least 0, below 1.
pub fn ema_decay(s: &str) -> Result<f32, String> {
    let d = real_in(s, f64::MIN..=f64::MAX, "a decay such as 0.99")?;
    if (0.0..1.0).contains(&d) {
        Ok(d as f32)
    } else {
        Err(format!("the decay must be at least 0 and below 1, not {d}"))
    }
}

/// A count of at least 1 and at most `max`.
fn count(s: &str, max: usize, what: &str) -> Result<usize, String> {
    number_in(s, 1..=max, what)
}

/// The lookahead queue length N (the search tree's depth): 1 to 16.
/// A gripper footprint `XxY` in grid cells, both positive.
pub fn gripper(s: &str) -> Result<(u16, u16), String> {
    s.split_once(['x', 'X'])
        .and_then(|(a, b)| Some((a.trim().parse::<u16>().ok()?, b.trim().parse::<u16>().ok()?)))
        .filter(|&(a, b)| a > 0 && b > 0)
        .ok_or_else(|| format!("`{s}`: expected XxY with two positive integers, e.g. 20x20"))
}

pub fn lookahead(s: &str) -> Result<usize, String> {
    count(s, 16, "the lookahead N")
}

/// The familiarity window w: 1 to 16 parcels (the longest lookahead queue).
pub fn alpha_window(s: &str) -> Result<usize, String> {
    count(s, 16, "the familiarity window")
}

/// κ of the critics' ensemble: 0 to 10.
pub fn pessimism(s: &str) -> Result<f64, String> {
    real_in(s, 0.0..=10.0, "the pessimism κ")
}

/// Continuations the `mix` plan end averages over: 1 to 64.
pub fn mix_samples(s: &str) -> Result<usize, String> {
    number_in(s, PlanEndOptions::MIX_SAMPLES, "mix continuations")
}

/// Placements of a continuation's parcel the plan end tries: 1 to 8.
pub fn end_moves(s: &str) -> Result<usize, String> {
    number_in(s, PlanEndOptions::END_MOVES, "plan-end moves")
}

/// Parcels forecast behind the queue: 0 (none) to 16.
pub fn forecast(s: &str) -> Result<usize, String> {
    number_in(s, PlanEndOptions::FORECAST, "forecast parcels")
}

/// Search trials per decision: 1 to 1 000 000.
pub fn trials(s: &str) -> Result<u32, String> {
    count(
        s,
        packline::policy::MAX_TRIALS as usize,
        "trials per decision",
    )
    .map(|v| v as u32)
}

/// Worker threads: 1 to 1024.
pub fn threads(s: &str) -> Result<usize, String> {
    count(s, 1024, "threads")
}

/// Parcels per window, the stride between windows, or windows to take: at least 1.
pub fn windows(s: &str) -> Result<usize, String> {
    count(s, usize::MAX, "a count of parcels or windows")
}

/// Candidate placements kept per decision: 1 to 10 000.
pub fn candidate_cap(s: &str) -> Result<usize, String> {
    count(s, 10_000, "the candidate cap")
}

/// Trials per round of the MCTS searches: 1 to 1024.
pub fn batch(s: &str) -> Result<usize, String> {
    count(s, 1024, "trials per round")
}

/// A network's width: 1 to 1024 (a wider one would not train on a line controller).
pub fn width(s: &str) -> Result<usize, String> {
    count(s, 1024, "a network width")
}

/// Transformer blocks: 1 to 16.
pub fn layers(s: &str) -> Result<usize, String> {
    count(s, 16, "transformer blocks")
}

/// EMS rows a GOPT critic sees: 1 to 1000.
pub fn ems_rows(s: &str) -> Result<usize, String> {
    count(s, 1000, "EMS rows")
}

/// Episodes (per update, for validation): 1 to 1 000 000.
pub fn episodes(s: &str) -> Result<usize, String> {
    count(s, 1_000_000, "a number of episodes")
}

/// Anything counted from 1 up (states, parcels, placements).
pub fn at_least_one(s: &str) -> Result<u64, String> {
    number_in(s, 1..=u64::MAX, "a count of at least 1")
}

/// Simulated or served lines of a console: 1 to 9 (one key each).
pub fn console_lines(s: &str) -> Result<usize, String> {
    count(s, 9, "console lines")
}

/// Lines a service runs or a feed drives: 1 to 64.
pub fn service_lines(s: &str) -> Result<usize, String> {
    count(s, 64, "lines")
}

/// Redraws per second: 1 to 120.
pub fn fps(s: &str) -> Result<u32, String> {
    count(s, 120, "redraws per second").map(|v| v as u32)
}

/// `HOST:PORT` with a port 0–65535 (`--listen`): a host name stays a name (it is resolved when
/// the service binds), a port that is not a number is a usage error here.
pub fn host_port(s: &str) -> Result<String, String> {
    let (host, port) = s
        .rsplit_once(':')
        .ok_or_else(|| format!("`{s}`: expected HOST:PORT, e.g. 127.0.0.1:7878"))?;
    if host.is_empty() {
        return Err(format!("`{s}`: no host before the port"));
    }
    port.parse::<u16>()
        .map_err(|_| format!("`{s}`: the port `{port}` is not a number from 0 to 65535"))?;
    Ok(s.to_string())
}

/// A loopback `IP:PORT` (`--foxglove`): the live Foxglove view has no authentication of its
/// own, so it is reached through `ssh -L`, never bound beyond this machine.
pub fn loopback_addr(s: &str) -> Result<std::net::SocketAddr, String> {
    host_port(s)?;
    let a: std::net::SocketAddr = s
        .parse()
        .map_err(|_| format!("`{s}`: expected IP:PORT, e.g. 127.0.0.1:8765"))?;
    if !a.ip().is_loopback() {
        return Err(format!(
            "`{s}`: the Foxglove view has no authentication; bind it to 127.0.0.1 and reach it through `ssh -L PORT:127.0.0.1:PORT`"
        ));
    }
    Ok(a)
}

#[cfg(test)]
mod tests {

    /// Every listed name parses, and prints back as itself: the lists hold the types' names.
    #[test]
    fn the_listed_names_are_the_types_names() {
        use packline::data::Preset;
        use packline::packing::{Setting, StabilityRule};
        for n in SETTINGS {
            assert_eq!(n.parse::<Setting>().unwrap().to_string(), *n);
        }
        for n in STABILITY_RULES {
            assert_eq!(n.parse::<StabilityRule>().unwrap().to_string(), *n);
        }
        for n in PRESETS {
            assert!(n.parse::<Preset>().is_ok(), "{n}");
        }
    }

    use super::*;

    #[test]
    fn every_bad_value_is_named_and_none_is_clamped() {
        assert!(c_puct("NaN").unwrap_err().contains("not a finite number"));
        assert!(lambda("inf").unwrap_err().contains("not a finite number"));
        assert!(lambda("1e308").unwrap_err().contains("out of range"));
        assert!(learning_rate("NaN").is_err());
        assert!(millis("1e308").unwrap_err().contains("out of range"));
        assert!(millis("0").unwrap_err().contains("not positive"));
        assert!(rate("1e-9").unwrap_err().contains("out of range"));
        assert!(width("0").unwrap_err().contains("out of range"));
        assert!(lookahead("0").is_err() && trials("0").is_err() && threads("0").is_err());
        assert!(windows("0").is_err() && candidate_cap("0").is_err());
        assert!(service_lines("0").is_err());
        assert!(ema_decay("1").is_err());
        assert_eq!(c_puct("1.5"), Ok(1.5));
        assert_eq!(lookahead("4"), Ok(4));
        assert!(forecast("17").unwrap_err().contains("out of range"));
        assert_eq!((forecast("0"), forecast("4")), (Ok(0), Ok(4)));
        assert!(mix_samples("0").is_err() && mix_samples("65").is_err());
        assert_eq!(mix_samples("8"), Ok(8));
        assert!(end_moves("0").is_err() && end_moves("9").is_err());
        assert_eq!(end_moves("3"), Ok(3));
        assert_eq!(width("64"), Ok(64));
        assert!(
            gripper("0x0")
                .unwrap_err()
                .contains("two positive integers")
        );
        assert!(gripper("20").is_err() && gripper("ax3").is_err());
        assert_eq!(
            (gripper("20x20"), gripper("2X3")),
            (Ok((20, 20)), Ok((2, 3)))
        );
    }
}

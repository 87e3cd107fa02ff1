//! Themes: TOML files in `themes/` (compiled in), each colour an RGB value with a 256-colour
//! fallback, and the colour depth the terminal gets (`--color`, `NO_COLOR`).

use ratatui::style::Color;
use serde::Deserialize;

/// A theme or config file that cannot be used, named with its file (and line and column where
/// the TOML parser gives them).
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read; the cause is the `source`.
    #[error("{file}")]
    Read {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// The TOML does not parse. `message` is the parser's one-line message: its `Display` also
    /// draws the source line under it, which a status line or `{e:#}` cannot show.
    #[error("{file}{}: {message}", at.map_or(String::new(), |(l, c)| format!(": line {l}, column {c}")))]
    Toml {
        file: String,
        /// Line and column, from 1.
        at: Option<(usize, usize)>,
        message: String,
    },
    /// It parses, and a value is out of what it may be.
    #[error("{file}: {message}")]
    Invalid { file: String, message: String },
    #[error("unknown theme `{name}`; themes: {known}")]
    UnknownTheme { name: String, known: String },
}

impl ConfigError {
    /// `name` is none of the themes `known`.
    pub fn unknown_theme<'a>(name: &str, known: impl Iterator<Item = &'a str>) -> ConfigError {
        ConfigError::UnknownTheme {
            name: name.to_string(),
            known: known.collect::<Vec<_>>().join(", "),
        }
    }
}

/// One colour of a theme.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
pub struct ThemeColor {
    pub rgb: [u8; 3],
    pub c256: u8,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct Theme {
    pub name: String,
    #[serde(default)]
    pub mono: bool,
    pub highlight: ThemeColor,
    pub text: ThemeColor,
    pub dim: ThemeColor,
    pub mark: ThemeColor,
    pub bands: Vec<ThemeColor>,
    /// What must be acted on now: stale data, a lost connection, a line behind its feed.
    #[serde(default = "alert")]
    pub alert: ThemeColor,
    /// What deserves a look: a low familiarity, a shift alarm.
    #[serde(default = "warn")]
    pub warn: ThemeColor,
}

/// A theme's `alert` colour where it names none: red.
fn alert() -> ThemeColor {
    ThemeColor {
        rgb: [220, 50, 47],
        c256: 160,
    }
}

/// A theme's `warn` colour where it names none: amber.
fn warn() -> ThemeColor {
    ThemeColor {
        rgb: [215, 153, 33],
        c256: 172,
    }
}

/// How many colours the terminal gets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColorMode {
    TrueColor,
    C256,
    C16,
    None,
}

impl std::str::FromStr for ColorMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "truecolor" => Ok(ColorMode::TrueColor),
            "256" => Ok(ColorMode::C256),
            "16" => Ok(ColorMode::C16),
            "none" => Ok(ColorMode::None),
            "auto" => Ok(ColorMode::auto()),
            _ => Err(format!(
                "unknown colour mode `{s}`; expected auto, truecolor, 256, 16 or none"
            )),
        }
    }
}

impl ColorMode {
    /// From the environment: `NO_COLOR` → none, `COLORTERM=truecolor|24bit` → truecolor, a
    /// `TERM` with 256 → 256, else 16.
    pub fn auto() -> Self {
        if std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty()) {
            return ColorMode::None;
        }
        let colorterm = std::env::var("COLORTERM").unwrap_or_default();
        if colorterm.contains("truecolor") || colorterm.contains("24bit") {
            return ColorMode::TrueColor;
        }
        if std::env::var("TERM").unwrap_or_default().contains("256") {
            return ColorMode::C256;
        }
        ColorMode::C16
    }
}

/// The shipped themes, in the order `t` cycles them.
pub const THEMES: [(&str, &str); 4] = [
    ("dark", include_str!("../../themes/dark.toml")),
    ("light", include_str!("../../themes/light.toml")),
    (
        "high-contrast",
        include_str!("../../themes/high-contrast.toml"),
    ),
    ("mono", include_str!("../../themes/mono.toml")),
];

impl Theme {
    /// A theme from the TOML `text` of `file` (named in errors, with the line and column).
    pub fn parse(text: &str, file: &str) -> Result<Theme, ConfigError> {
        let t: Theme = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
        if t.bands.len() < 2 {
            return Err(ConfigError::Invalid {
                file: file.to_string(),
                message: "`bands` needs at least 2 colours".into(),
            });
        }
        Ok(t)
    }

    /// A shipped theme.
    pub fn by_name(name: &str) -> Result<Theme, ConfigError> {
        let (_, text) = THEMES
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| ConfigError::unknown_theme(name, THEMES.iter().map(|t| t.0)))?;
        Theme::parse(text, &format!("themes/{name}.toml"))
    }

    /// The colour as this terminal can show it (`None` when it shows none).
    pub fn color(&self, c: ThemeColor, mode: ColorMode) -> Option<Color> {
        if self.mono {
            return None;
        }
        match mode {
            ColorMode::TrueColor => Some(Color::Rgb(c.rgb[0], c.rgb[1], c.rgb[2])),
            ColorMode::C256 => Some(Color::Indexed(c.c256)),
            ColorMode::C16 => Some(nearest16(c.rgb)),
            ColorMode::None => None,
        }
    }
}

/// The height bands in 16 colours, low to high: the nearest ANSI colour of each band would
/// merge neighbours (two cyans, two yellows, a black floor on a black terminal), so 16 colours
/// get a ramp of their own, one distinct colour per band.
const BANDS16: [Color; 8] = [
    Color::DarkGray,
    Color::Blue,
    Color::Cyan,
    Color::Green,
    Color::Yellow,
    Color::Red,
    Color::Magenta,
    Color::White,
];

impl Theme {
    /// The height bands as this terminal can show them, low to high (empty when it shows no
    /// colour: the map then draws shade glyphs).
    pub fn band_colors(&self, mode: ColorMode) -> Vec<Color> {
        match mode {
            _ if self.mono => Vec::new(),
            ColorMode::None => Vec::new(),
            ColorMode::C16 => (0..self.bands.len())
                .map(|i| BANDS16[i.min(BANDS16.len() - 1)])
                .collect(),
            _ => self
                .bands
                .iter()
                .filter_map(|c| self.color(*c, mode))
                .collect(),
        }
    }
}

/// A TOML error in `text` of `file` (the themes and the config), with its line and column.
pub(crate) fn toml_error(file: &str, text: &str, e: &toml::de::Error) -> ConfigError {
    let at = e.span().map(|s| {
        let before = &text[..s.start.min(text.len())];
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        (line, col)
    });
    ConfigError::Toml {
        file: file.to_string(),
        at,
        message: e.message().to_string(),
    }
}

/// The nearest of the 16 ANSI colours.
fn nearest16(rgb: [u8; 3]) -> Color {
    const ANSI: [([u8; 3], Color); 16] = [
        ([0, 0, 0], Color::Black),
        ([128, 0, 0], Color::Red),
        ([0, 128, 0], Color::Green),
        ([128, 128, 0], Color::Yellow),
        ([0, 0, 128], Color::Blue),
        ([128, 0, 128], Color::Magenta),
        ([0, 128, 128], Color::Cyan),
        ([192, 192, 192], Color::Gray),
        ([128, 128, 128], Color::DarkGray),
        ([255, 0, 0], Color::LightRed),
        ([0, 255, 0], Color::LightGreen),
        ([255, 255, 0], Color::LightYellow),
        ([0, 0, 255], Color::LightBlue),
        ([255, 0, 255], Color::LightMagenta),
        ([0, 255, 255], Color::LightCyan),
        ([255, 255, 255], Color::White),
    ];
    let d = |a: [u8; 3]| {
        (0..3)
            .map(|i| (a[i] as i32 - rgb[i] as i32).pow(2))
            .sum::<i32>()
    };
    ANSI.iter()
        .min_by_key(|(c, _)| d(*c))
        .map(|(_, c)| *c)
        .unwrap_or(Color::White)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_theme_parses_and_maps_to_every_depth() {
        for (name, _) in THEMES {
            let t = Theme::by_name(name).unwrap();
            assert_eq!(t.bands.len(), 6, "{name}");
            for mode in [
                ColorMode::TrueColor,
                ColorMode::C256,
                ColorMode::C16,
                ColorMode::None,
            ] {
                let c = t.color(t.bands[3], mode);
                assert_eq!(
                    c.is_some(),
                    !t.mono && mode != ColorMode::None,
                    "{name} {mode:?}"
                );
            }
        }
        assert!(
            Theme::by_name("nope")
                .unwrap_err()
                .to_string()
                .contains("themes: dark, light")
        );
        assert!(
            Theme::parse("name = 1", "themes/x.toml")
                .unwrap_err()
                .to_string()
                .starts_with("themes/x.toml")
        );
        assert_eq!(nearest16([250, 10, 10]), Color::LightRed);
        // Every band its own colour at every depth, and its own glyph without colour.
        for (name, _) in THEMES {
            let t = Theme::by_name(name).unwrap();
            for mode in [ColorMode::TrueColor, ColorMode::C256, ColorMode::C16] {
                let b = t.band_colors(mode);
                let distinct: std::collections::HashSet<String> =
                    b.iter().map(|c| format!("{c:?}")).collect();
                assert_eq!(distinct.len(), b.len(), "{name} {mode:?}: {b:?}");
                assert_eq!(b.is_empty(), t.mono, "{name} {mode:?}");
            }
            assert!(t.band_colors(ColorMode::None).is_empty());
        }
        let shades: std::collections::HashSet<char> =
            crate::console::heightmap::SHADES.into_iter().collect();
        assert_eq!(shades.len(), crate::console::heightmap::SHADES.len());
        assert_ne!(
            Theme::by_name("dark").unwrap().band_colors(ColorMode::C16)[0],
            Color::Black,
            "the floor shows on a black terminal"
        );
        assert_eq!(
            Theme::by_name("dark").unwrap().color(
                ThemeColor {
                    rgb: [1, 2, 3],
                    c256: 99
                },
                ColorMode::C256
            ),
            Some(Color::Indexed(99))
        );
    }
}

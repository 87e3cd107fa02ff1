//! The operator's own settings, kept where k9s and lazygit keep theirs:
//! `$XDG_CONFIG_HOME/packline/` (or `~/.config/packline/` when XDG_CONFIG_HOME is not set).
//!
//! - `config.toml` sets the console's defaults; a flag on the command line still wins:
//!
//!   ```toml
//!   [console]
//!   lines = 6                  # 1 to 9
//!   theme = "high-contrast"    # a shipped theme or one of the user's
//!   color = "256"              # auto, truecolor, 256, 16 or none
//!   connect = "10.0.0.5:7878"  # attach to this service instead of the demo
//!
//!   [site]                     # the site console: several services at once
//!   controllers = [
//!     { name = "dock-1", addr = "10.0.0.5:7878", token_file = "/etc/packline/dock-1.token" },
//!     { name = "dock-2", addr = "10.0.0.6:7878" },
//!   ]
//!   ```
//!
//! - `themes/NAME.toml` adds a theme NAME, in the format of the shipped ones (`themes/` in the
//!   repository). `t` in the console cycles through the shipped themes, then the user's.
//!
//! A file that does not parse is an error that names the file, the line and the field, never a
//! silent fallback.

use std::path::{Path, PathBuf};

use serde::Deserialize;

pub use super::theme::ConfigError;
use super::theme::{THEMES, Theme, toml_error};

/// `config.toml`.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Config {
    #[serde(default)]
    pub console: ConsoleDefaults,
    #[serde(default)]
    pub site: Site,
}

/// The `[site]` table: the services a plain `packline console` watches at once.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Site {
    #[serde(default)]
    pub controllers: Vec<SiteController>,
}

/// One of `[site] controllers`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SiteController {
    pub name: String,
    pub addr: String,
    /// Its token file (`serve --token-file`), if it has one.
    pub token_file: Option<PathBuf>,
}

/// The `[console]` table.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ConsoleDefaults {
    pub lines: Option<usize>,
    pub theme: Option<String>,
    pub color: Option<String>,
    pub connect: Option<String>,
}

/// The folder: `$XDG_CONFIG_HOME/packline`, else `$HOME/.config/packline`.
pub fn dir() -> Option<PathBuf> {
    let xdg = std::env::var_os("XDG_CONFIG_HOME")
        .map(PathBuf::from)
        .filter(|p| p.is_absolute());
    let base =
        xdg.or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))?;
    Some(base.join("packline"))
}

/// Parses a `config.toml`'s text (`path` names it in errors).
pub fn parse(text: &str, path: &Path) -> Result<Config, ConfigError> {
    let c: Config =
        toml::from_str(text).map_err(|e| toml_error(&path.display().to_string(), text, &e))?;
    if let Some(n) = c.console.lines
        && !(1..=9).contains(&n)
    {
        return Err(ConfigError::Invalid {
            file: path.display().to_string(),
            message: format!("[console] lines = {n}: the console shows 1 to 9 lines"),
        });
    }
    for s in &c.site.controllers {
        if let Err(e) = s.addr.parse::<crate::serve::site::Controller>()
            && !s.name.is_empty()
        {
            return Err(ConfigError::Invalid {
                file: path.display().to_string(),
                message: format!("[site] controller {}: addr: {e}", s.name),
            });
        }
        if s.name.is_empty() || s.name.contains('/') {
            return Err(ConfigError::Invalid {
                file: path.display().to_string(),
                message: format!("[site] controller `{}`: a name, without `/`", s.name),
            });
        }
    }
    Ok(c)
}

/// The user's `config.toml`, or the defaults when there is none.
pub fn load() -> Result<Config, ConfigError> {
    let Some(path) = dir().map(|d| d.join("config.toml")) else {
        return Ok(Config::default());
    };
    match std::fs::read_to_string(&path) {
        Ok(text) => parse(&text, &path),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Config::default()),
        Err(source) => Err(ConfigError::Read {
            file: path.display().to_string(),
            source,
        }),
    }
}

/// The user's themes (`themes/*.toml` in [`dir`]), by file name.
pub fn user_themes() -> Result<Vec<Theme>, ConfigError> {
    let Some(folder) = dir().map(|d| d.join("themes")) else {
        return Ok(Vec::new());
    };
    let Ok(entries) = std::fs::read_dir(&folder) else {
        return Ok(Vec::new());
    };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    paths.sort();
    paths
        .iter()
        .map(|p| {
            let text = std::fs::read_to_string(p).map_err(|source| ConfigError::Read {
                file: p.display().to_string(),
                source,
            })?;
            let mut t = Theme::parse(&text, &p.display().to_string())?;
            t.name = p
                .file_stem()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned();
            Ok(t)
        })
        .collect()
}

/// Every theme `t` cycles through: the shipped ones, then the user's (a user theme with a
/// shipped name replaces it in place).
pub fn all_themes(user: &[Theme]) -> Vec<Theme> {
    let mut all: Vec<Theme> = THEMES
        .iter()
        .map(|(n, _)| {
            user.iter()
                .find(|u| u.name == *n)
                .cloned()
                .unwrap_or_else(|| Theme::by_name(n).expect("a shipped theme parses"))
        })
        .collect();
    all.extend(
        user.iter()
            .filter(|u| !THEMES.iter().any(|(n, _)| *n == u.name))
            .cloned(),
    );
    all
}

/// The theme called `name` among `themes`.
pub fn find(themes: &[Theme], name: &str) -> Result<Theme, ConfigError> {
    themes
        .iter()
        .find(|t| t.name == name)
        .cloned()
        .ok_or_else(|| ConfigError::unknown_theme(name, themes.iter().map(|t| t.name.as_str())))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every `config.toml` example of the guides (the operator's and the integrator's, where
    /// the README's sections went) parses as written, `[site]` included.
    #[test]
    fn the_guides_config_examples_parse() {
        let guides = [
            include_str!("../../docs/guide/operator.md"),
            include_str!("../../docs/guide/integrator.md"),
        ];
        let blocks: Vec<&str> = guides
            .iter()
            .flat_map(|g| g.split("```toml\n").skip(1))
            .map(|b| b.split("```").next().unwrap_or(""))
            .collect();
        assert!(blocks.len() >= 2, "the guides have their config examples");
        let mut sites = 0;
        for b in blocks {
            let c = parse(b, Path::new("docs/guide")).unwrap_or_else(|e| panic!("{e}\n{b}"));
            sites += c.site.controllers.len();
        }
        assert!(sites >= 2, "the [site] example names its controllers");
        let bad = "[site]\ncontrollers = [{ name = \"a/b\", addr = \"h:1\" }]\n";
        assert!(parse(bad, Path::new("c.toml")).is_err());
    }

    #[test]
    fn a_bad_config_names_its_file_line_and_field() {
        let p = Path::new("/home/op/.config/packline/config.toml");
        let ok = parse("[console]\nlines = 6\ntheme = \"light\"\n", p).unwrap();
        assert_eq!(ok.console.lines, Some(6));
        let e = parse("[console]\nlines = 6\nthemes = \"light\"\n", p)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("/home/op/.config/packline/config.toml: line 3"),
            "{e}"
        );
        assert!(e.contains("themes"), "{e}");
        let e = parse("[console]\nlines = \"six\"\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2"), "{e}");
        let e = parse("[console]\nlines = 12\n", p).unwrap_err().to_string();
        assert!(e.contains("1 to 9"), "{e}");
    }

    #[test]
    fn user_themes_join_the_cycle_and_can_replace_a_shipped_one() {
        let mut mine = Theme::by_name("light").unwrap();
        mine.name = "mine".into();
        let mut dark = Theme::by_name("mono").unwrap();
        dark.name = "dark".into();
        let all = all_themes(&[mine.clone(), dark.clone()]);
        let names: Vec<&str> = all.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(names, ["dark", "light", "high-contrast", "mono", "mine"]);
        assert!(all[0].mono, "the user's dark replaced the shipped one");
        assert_eq!(find(&all, "mine").unwrap(), mine);
        assert!(find(&all, "nope").unwrap_err().to_string().contains("mine"));
    }
}

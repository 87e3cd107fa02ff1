//! `packline man [--dir DIR]`: the man pages, generated from the clap definition (every command,
//! flag and planner name) with the sections clap does not know: the console's KEYS (from its
//! one key table), FILES, ENVIRONMENT and EXIT STATUS. With `--dir`, one page per command
//! (`packline.1`, `packline-eval.1`, `packline-site-status.1`, …), so that every `packline-…(1)`
//! the main page names is there.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use packline::console::keys::{self, Screen};

#[derive(Args)]
pub(crate) struct ManArgs {
    /// Write every page (the main one and one per command) into this folder, instead of the
    /// main page on stdout.
    #[arg(long, value_name = "DIR")]
    pub(crate) dir: Option<PathBuf>,
}

/// Text for roff: backslashes doubled, and a leading `.` or `'` kept from reading as a request.
fn roff(s: &str) -> String {
    let s = s.replace('\\', "\\\\").replace('-', "\\-");
    if s.starts_with('.') || s.starts_with('\'') {
        format!("\\&{s}")
    } else {
        s
    }
}

/// A section of tagged paragraphs.
fn tagged(out: &mut String, title: &str, rows: &[(String, String)]) {
    out.push_str(&format!(".SH {title}\n"));
    for (tag, what) in rows {
        out.push_str(&format!(".TP\n\\fB{}\\fR\n{}\n", roff(tag), roff(what)));
    }
}

/// The sections a page adds to clap's: the console's keys on the screens the command shows,
/// FILES and ENVIRONMENT for the commands that read them (the console, replay, the main page),
/// and EXIT STATUS on every page.
fn extra(page_name: &str) -> String {
    let (screens, looks): (&[Screen], bool) = match page_name {
        "packline" => (
            &[Screen::Live, Screen::Attached, Screen::Site, Screen::Replay],
            true,
        ),
        "packline-console" => (&[Screen::Live, Screen::Attached, Screen::Site], true),
        "packline-replay" => (&[Screen::Replay], true),
        _ => (&[], false),
    };
    let mut out = String::new();
    for (screen, name) in [
        (Screen::Live, "KEYS (the console on simulated lines)"),
        (
            Screen::Attached,
            "KEYS (console \\-\\-connect: a service's lines)",
        ),
        (
            Screen::Site,
            "KEYS (the site overview, several \\-\\-connect)",
        ),
        (Screen::Replay, "KEYS (packline replay)"),
    ]
    .into_iter()
    .filter(|(screen, _)| screens.contains(screen))
    {
        let rows: Vec<(String, String)> = keys::help(screen)
            .into_iter()
            .map(|(k, w)| (k.to_string(), w.to_string()))
            .collect();
        out.push_str(&format!(".SH {name}\n"));
        for (tag, what) in rows {
            out.push_str(&format!(".TP\n\\fB{}\\fR\n{}\n", roff(&tag), roff(&what)));
        }
    }
    let s = |a: &str, b: &str| (a.to_string(), b.to_string());
    if looks {
        tagged(
            &mut out,
            "FILES",
            &[
                s(
                    "$XDG_CONFIG_HOME/packline/config.toml",
                    "The console's defaults ([console]: lines, theme, color, connect) and the site console's services ([site] controllers); flags win. Without XDG_CONFIG_HOME, ~/.config/packline/.",
                ),
                s(
                    "$XDG_CONFIG_HOME/packline/themes/NAME.toml",
                    "A theme of the user's, in the format of the shipped ones; t cycles through them after the shipped themes.",
                ),
                s(
                    "models/default.json, models/gopt-default.json",
                    "The learned models compiled into packline (--model and --gopt-model give others).",
                ),
                s(
                    "TOKEN FILE (serve --token-file)",
                    "One bare token (every role), or lines ROLE NAME TOKEN with ROLE viewer, operator or controller; # starts a comment.",
                ),
            ],
        );
        tagged(
            &mut out,
            "ENVIRONMENT",
            &[
                s(
                    "NO_COLOR",
                    "When set and not empty, the console draws without colour.",
                ),
                s(
                    "TERM, COLORTERM",
                    "The console's colour depth under --color auto; TERM=dumb gets a message instead of the console.",
                ),
                s(
                    "XDG_CONFIG_HOME, HOME",
                    "Where config.toml and the user's themes are (see FILES).",
                ),
                s(
                    "RAYON_NUM_THREADS",
                    "Worker threads of eval, train and the searches' batched passes (default: one per core).",
                ),
            ],
        );
    }
    tagged(
        &mut out,
        "EXIT STATUS",
        &[
            s("0", "Success."),
            s(
                "1",
                "An error, said on stderr with the file, line and field where it has one; site status when a controller does not answer.",
            ),
            s("2", "A flag or value the command does not take (usage)."),
            s(
                "130",
                "A second SIGINT or SIGTERM while the first was being acted on.",
            ),
        ],
    );
    out
}

/// Renders `cmd`'s page as `clap_mangen::Man::render` does, the page's own sections
/// ([`extra`]) before its version.
fn page(cmd: clap::Command, w: &mut dyn Write) -> std::io::Result<()> {
    let name = cmd.get_display_name().unwrap_or(cmd.get_name()).to_string();
    let has_args = cmd.get_arguments().any(|a| !a.is_hide_set());
    let has_subs = cmd.get_subcommands().any(|s| !s.is_hide_set());
    let has_after = cmd.get_after_long_help().is_some() || cmd.get_after_help().is_some();
    let has_version = cmd.get_version().is_some() || cmd.get_long_version().is_some();
    let man = clap_mangen::Man::new(cmd);
    man.render_title(w)?;
    man.render_name_section(w)?;
    man.render_synopsis_section(w)?;
    man.render_description_section(w)?;
    if has_args {
        man.render_options_section(w)?;
    }
    if has_subs {
        man.render_subcommands_section(w)?;
    }
    if has_after {
        man.render_extra_section(w)?;
    }
    w.write_all(extra(&name).as_bytes())?;
    if has_version {
        man.render_version_section(w)?;
    }
    Ok(())
}

/// Every command's page under `dir`, named as `packline-…(1)` references name it.
/// (A built command names its subcommands `packline-eval`, `packline-site-status`, ….)
fn pages(cmd: &clap::Command, dir: &std::path::Path) -> Result<usize> {
    let mut n = 0;
    for sub in cmd.get_subcommands().filter(|s| !s.is_hide_set()) {
        let name = sub.get_display_name().unwrap_or(sub.get_name()).to_string();
        n += pages(sub, dir)?;
        let sub = sub.clone();
        let path = dir.join(format!("{name}.1"));
        let mut f =
            std::fs::File::create(&path).with_context(|| format!("writing {}", path.display()))?;
        page(sub, &mut f).with_context(|| format!("writing {}", path.display()))?;
        f.flush()
            .with_context(|| format!("writing {}", path.display()))?;
        n += 1;
    }
    Ok(n)
}

/// `packline man`: the main page on stdout, or every page into `--dir`.
pub(crate) fn exec(a: ManArgs) -> Result<ExitCode> {
    let mut cmd = super::command().disable_help_subcommand(true);
    cmd.build();
    match &a.dir {
        None => {
            let mut out = std::io::stdout().lock();
            page(cmd, &mut out).context("writing the man page")?;
            out.flush().context("writing the man page")?;
        }
        Some(dir) => {
            std::fs::create_dir_all(dir).with_context(|| format!("making {}", dir.display()))?;
            let n = pages(&cmd, dir)?;
            let main = dir.join("packline.1");
            let mut f = std::fs::File::create(&main)
                .with_context(|| format!("writing {}", main.display()))?;
            page(cmd, &mut f).with_context(|| format!("writing {}", main.display()))?;
            f.flush()
                .with_context(|| format!("writing {}", main.display()))?;
            eprintln!("wrote {} pages into {}", n + 1, dir.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

//! The house's own checks: no document links outside the repository or to a file that is not
//! there, and no circle in the import graph (between the rooms, nor inside any).

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The repository's Markdown documents: the tracked ones where git knows them, else every
/// `.md` outside `target/`.
fn documents() -> Vec<PathBuf> {
    let root = root();
    let tracked = Command::new("git")
        .args(["ls-files", "-z", "--", "*.md"])
        .current_dir(&root)
        .output()
        .ok()
        .filter(|o| o.status.success() && !o.stdout.is_empty());
    if let Some(o) = tracked {
        return o
            .stdout
            .split(|&b| b == 0)
            .filter(|p| !p.is_empty())
            .map(|p| root.join(String::from_utf8_lossy(p).as_ref()))
            .filter(|p| p.exists())
            .collect();
    }
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let p = e.path();
            let name = e.file_name();
            if p.is_dir() {
                if name != "target" && name != ".git" {
                    walk(&p, out);
                }
            } else if p.extension().is_some_and(|x| x == "md") {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    walk(&root, &mut out);
    out
}

/// The targets of the Markdown links `[text](target)` in `text`, with their line numbers.
fn links(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut in_code = false;
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            in_code = !in_code;
            continue;
        }
        if in_code {
            continue;
        }
        let mut rest = line;
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let Some(end) = after.find(')') else { break };
            out.push((i + 1, after[..end].trim().to_string()));
            rest = &after[end..];
        }
    }
    out
}

#[test]
fn no_document_links_outside_the_repository_or_to_a_missing_file() {
    let root = root().canonicalize().unwrap();
    let docs = documents();
    assert!(
        docs.iter().any(|d| d.ends_with("README.md")),
        "no README.md among {docs:?}"
    );
    let mut bad = Vec::new();
    for doc in &docs {
        let text = std::fs::read_to_string(doc).unwrap();
        let name = doc.strip_prefix(&root).unwrap_or(doc).display().to_string();
        for (n, line) in text.lines().enumerate() {
            if line.contains("../shared") {
                bad.push(format!(
                    "{name}:{}: names ../shared, which a clone does not have",
                    n + 1
                ));
            }
        }
        for (n, target) in links(&text) {
            let path = target
                .split('#')
                .next()
                .unwrap_or("")
                .split(' ')
                .next()
                .unwrap_or("");
            if path.is_empty() || path.contains("://") || path.starts_with("mailto:") {
                continue;
            }
            let resolved = doc.parent().unwrap().join(path);
            match resolved.canonicalize() {
                Ok(p) if p.starts_with(&root) => {}
                Ok(p) => bad.push(format!(
                    "{name}:{n}: `{target}` is outside the repository ({})",
                    p.display()
                )),
                Err(_) => bad.push(format!("{name}:{n}: `{target}` does not exist")),
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn the_links_reader_finds_links_and_skips_code() {
    let text = "see [a](docs/a.md) and [b](b.md#x)\n```\n[c](nope.md)\n```\n[d](https://x)";
    let l: Vec<String> = links(text).into_iter().map(|(_, t)| t).collect();
    assert_eq!(l, ["docs/a.md", "b.md#x", "https://x"]);
}

/// `docs/experiments/imports.py` between the rooms and inside each: exit 0, no circle.
#[test]
fn the_import_graph_has_no_circle() {
    let script = root().join("docs/experiments/imports.py");
    let rooms: Vec<String> = std::fs::read_dir(root().join("src"))
        .unwrap()
        .flatten()
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(rooms.iter().any(|r| r == "console"), "{rooms:?}");
    let mut runs: Vec<Vec<String>> = vec![vec![]];
    runs.extend(rooms.iter().map(|r| vec!["--room".to_string(), r.clone()]));
    for args in runs {
        let out = Command::new("python3")
            .arg(&script)
            .args(&args)
            .output()
            .expect("python3 runs");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success() && text.contains("no circle"),
            "imports.py {args:?}: {text}{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

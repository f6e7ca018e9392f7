//! The repository stands alone: no file points at documents a user who clones it does not
//! have, and every `docs/design.md §N` / `docs/control.md §N` citation names a section that
//! exists. Reads the real files of the workspace; no processes.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The workspace root (this crate lives in `tests/`).
fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// Every `.rs`, `.md` and `.toml` file of the workspace, without build output and VCS data.
fn source_files() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            let name = entry.file_name().to_string_lossy().into_owned();
            if path.is_dir() {
                if !matches!(name.as_str(), "target" | ".git" | "out" | "node_modules") {
                    walk(&path, out);
                }
            } else if ["rs", "md", "toml"]
                .iter()
                .any(|ext| path.extension().is_some_and(|e| e == *ext))
            {
                out.push(path);
            }
        }
    }
    let mut out = Vec::new();
    walk(&workspace_root(), &mut out);
    assert!(
        out.len() > 50,
        "found only {} files: wrong root?",
        out.len()
    );
    out
}

/// The section numbers (`"2"`, `"2.5"`, ...) of the headings `## §N ...` in `doc`.
fn sections_of(doc: &str) -> BTreeSet<String> {
    let text = std::fs::read_to_string(workspace_root().join("docs").join(doc))
        .unwrap_or_else(|e| panic!("docs/{doc}: {e}"));
    text.lines()
        .filter(|l| l.starts_with('#'))
        .filter_map(|l| l.trim_start_matches('#').trim_start().strip_prefix('§'))
        .map(|rest| rest.split_whitespace().next().unwrap_or("").to_owned())
        .collect()
}

/// The `§N.M` numbers that follow each mention of `doc` in `text`: within 60 characters, up
/// to the next `.md`, `#` (a link anchor), `(` or blank line.
fn citations_of(text: &str, doc: &str) -> Vec<String> {
    let mut cited = Vec::new();
    for (at, _) in text.match_indices(doc) {
        let after = &text[at + doc.len()..];
        let end = after
            .char_indices()
            .take(60)
            .map(|(i, c)| i + c.len_utf8())
            .last()
            .unwrap_or(0);
        let window = &after[..end];
        let stop = [".md", "#", "(", "\n\n"]
            .iter()
            .filter_map(|s| window.find(s))
            .min()
            .unwrap_or(window.len());
        let window = &window[..stop];
        for piece in window.split('§').skip(1) {
            let number: String = piece
                .chars()
                .take_while(|c| c.is_ascii_digit() || *c == '.')
                .collect();
            let number = number.trim_end_matches('.').to_owned();
            if !number.is_empty() {
                cited.push(number);
            }
        }
    }
    cited
}

#[test]
fn no_file_points_outside_the_repository() {
    // Spelled in pieces so that this file does not match itself.
    let forbidden = [
        concat!("DESIGN", ".md"),
        concat!("vision-and", "-control"),
        concat!("../", "shared"),
        concat!("shared/", "reference"),
    ];
    let root = workspace_root();
    let mut found = Vec::new();
    for path in source_files() {
        let text = std::fs::read_to_string(&path).unwrap_or_default();
        for (n, line) in text.lines().enumerate() {
            if forbidden.iter().any(|f| line.contains(f)) {
                let rel = path.strip_prefix(&root).unwrap_or(&path);
                found.push(format!("{}:{}: {}", rel.display(), n + 1, line.trim()));
            }
        }
    }
    assert!(
        found.is_empty(),
        "references to documents outside the repository:\n{}",
        found.join("\n")
    );
}

#[test]
fn every_cited_doc_section_exists() {
    let docs = [
        ("design.md", sections_of("design.md")),
        ("control.md", sections_of("control.md")),
    ];
    for (doc, sections) in &docs {
        assert!(
            sections.contains("1") && sections.len() > 5,
            "{doc}: {sections:?}"
        );
    }
    let root = workspace_root();
    let mut missing = Vec::new();
    let mut checked = 0;
    for path in source_files() {
        let text = std::fs::read_to_string(&path).unwrap_or_default();
        for (doc, sections) in &docs {
            for number in citations_of(&text, doc) {
                checked += 1;
                if !sections.contains(&number) {
                    let rel = path.strip_prefix(&root).unwrap_or(&path);
                    missing.push(format!("{}: {doc} §{number}", rel.display()));
                }
            }
        }
    }
    assert!(checked > 30, "only {checked} citations found");
    assert!(
        missing.is_empty(),
        "citations of sections that do not exist:\n{}",
        missing.join("\n")
    );
}

#[test]
fn citations_are_read_across_lines_and_lists() {
    let text = "see (docs/control.md\n//! §2.5-§2.7) and docs/design.md §6.1's columns; \
                control.md §2.1, §2.3 and §3. [`design.md` §3](design.md#3-anchor).\n\n## §1";
    assert_eq!(
        citations_of(text, "control.md"),
        ["2.5", "2.7", "2.1", "2.3", "3"]
    );
    assert_eq!(citations_of(text, "design.md"), ["6.1", "3"]);
}

/// Each workspace package's directory relative to the root (`crates/keepsight-ipc`,
/// `tests`), from `cargo metadata`.
fn package_dirs() -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args([
            "metadata",
            "--no-deps",
            "--format-version",
            "1",
            "--offline",
        ])
        .current_dir(workspace_root())
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let root = workspace_root();
    let dirs: Vec<String> = meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let manifest = Path::new(p["manifest_path"].as_str().unwrap());
            let dir = manifest.parent().unwrap().strip_prefix(&root).unwrap();
            dir.to_string_lossy().into_owned()
        })
        .collect();
    assert!(dirs.len() > 20, "{dirs:?}");
    dirs
}

/// The rows of the markdown table that follows `heading` in `doc` (up to the next heading).
fn table_after(doc: &str, heading: &str) -> String {
    let start = doc
        .find(heading)
        .unwrap_or_else(|| panic!("no {heading:?}"));
    let rest = &doc[start + heading.len()..];
    let end = rest.find("\n#").unwrap_or(rest.len());
    rest[..end]
        .lines()
        .filter(|l| l.starts_with("| `"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn readme_layout_and_the_crate_map_list_every_package() {
    let root = workspace_root();
    let read = |f: &str| std::fs::read_to_string(root.join(f)).unwrap();
    let tables = [
        (
            "README.md ## Layout",
            table_after(&read("README.md"), "## Layout"),
        ),
        (
            "docs/architecture.md ## Crates",
            table_after(&read("docs/architecture.md"), "## Crates"),
        ),
    ];
    for dir in package_dirs() {
        for (name, table) in &tables {
            let listed =
                table.contains(&format!("| `{dir}` |")) || table.contains(&format!("| `{dir}/` |"));
            assert!(listed, "{name} does not list the package in {dir}");
        }
    }
}

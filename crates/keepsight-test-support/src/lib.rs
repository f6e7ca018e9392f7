//! Test support for keepsight's workspace: the workspace binaries, built on demand.
//!
//! Tests that start real processes (`keepsight`, the five services, the example node) call
//! [`bin_dir`] or [`binary`]. The first call in a test process runs
//! `cargo build --workspace --bins --tests` for the profile the test itself was built with
//! (`--release` when the test executable lives in `target/release`), so `cargo test
//! --workspace` passes on a fresh clone with nothing built before it, and never runs a stale
//! binary. When the binaries are up to date the build is a no-op of a second or two.
//!
//! Several test executables may start at once (`cargo test` runs them one after another, other
//! runners in parallel): a file lock in the profile directory lets one build at a time, and
//! cargo's own lock on the target directory does the rest.

mod python;
pub use python::{REQUIREMENTS, ensure_venv, python, venv_dir};

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The target triple this crate (and so the test linking it) was compiled for.
pub const COMPILED_TRIPLE: &str = env!("KEEPSIGHT_TEST_SUPPORT_TRIPLE");

/// Where and how the running test executable was built.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BuildLayout {
    /// The cargo target directory (`--target-dir`), e.g. `<workspace>/target`.
    pub target_dir: PathBuf,
    /// The target triple when the build used `--target`, else `None`.
    pub target: Option<String>,
    /// The cargo profile name (`dev`, `release`, or a custom profile).
    pub profile: String,
    /// The directory holding the binaries of that profile, e.g. `target/release`.
    pub bin_dir: PathBuf,
}

impl BuildLayout {
    /// The layout of a test executable at `exe`, which cargo puts in
    /// `<target_dir>[/<triple>]/<profile dir>/deps/`. `None` when `exe` is not laid out so.
    pub fn of_test_exe(exe: &Path) -> Option<BuildLayout> {
        let deps = exe.parent()?;
        if deps.file_name()? != "deps" {
            return None;
        }
        let bin_dir = deps.parent()?.to_path_buf();
        let profile = match bin_dir.file_name()?.to_str()? {
            "debug" => "dev".to_owned(),
            other => other.to_owned(),
        };
        let above = bin_dir.parent()?;
        // A `--target` build puts the profile directory one level deeper, under a directory
        // named after the triple the test was compiled for. (Markers such as CACHEDIR.TAG do
        // not tell: cargo writes that one only when it creates the target directory itself.)
        let (target_dir, target) = if above.file_name()? == COMPILED_TRIPLE {
            (
                above.parent()?.to_path_buf(),
                Some(COMPILED_TRIPLE.to_owned()),
            )
        } else {
            (above.to_path_buf(), None)
        };
        Some(BuildLayout {
            target_dir,
            target,
            profile,
            bin_dir,
        })
    }

    /// The `cargo build` arguments that build every binary of the workspace in this layout.
    pub fn build_args(&self, manifest: &Path) -> Vec<String> {
        let mut args = vec![
            "build".to_owned(),
            "--workspace".to_owned(),
            // With the test targets selected, cargo resolves features as `cargo test` does
            // (dev-dependencies included), so the binaries it builds are the very ones a
            // `cargo test` run has just built: no second build with other features.
            "--bins".to_owned(),
            "--tests".to_owned(),
            "--manifest-path".to_owned(),
            manifest.display().to_string(),
            "--target-dir".to_owned(),
            self.target_dir.display().to_string(),
            "--profile".to_owned(),
            self.profile.clone(),
        ];
        if let Some(triple) = &self.target {
            args.extend(["--target".to_owned(), triple.clone()]);
        }
        args
    }
}

/// The workspace root (the directory of the top-level `Cargo.toml`).
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .expect("crates/keepsight-test-support lies two levels below the workspace root")
        .to_path_buf()
}

/// The directory holding the workspace binaries of the profile this test was built with,
/// after building them (once per test process). Panics with the reason when the build fails.
pub fn bin_dir() -> &'static Path {
    static BUILT: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    match BUILT.get_or_init(build_workspace_bins) {
        Ok(dir) => dir,
        Err(reason) => panic!("keepsight-test-support: {reason}"),
    }
}

/// The path of workspace binary `name` (built by [`bin_dir`]); panics when the workspace has
/// no such binary.
pub fn binary(name: &str) -> PathBuf {
    let path = bin_dir().join(name);
    assert!(
        path.is_file(),
        "keepsight-test-support: {} is missing after `cargo build --workspace --bins --tests`: is `{name}` a binary of the workspace?",
        path.display()
    );
    path
}

fn build_workspace_bins() -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("test executable path: {e}"))?;
    let layout = BuildLayout::of_test_exe(&exe).ok_or_else(|| {
        format!(
            "{} is not in <target>/<profile>/deps/: run the tests through cargo",
            exe.display()
        )
    })?;
    let lock_path = layout.bin_dir.join(".keepsight-test-build.lock");
    let lock = File::create(&lock_path)
        .map_err(|e| format!("cannot create {}: {e}", lock_path.display()))?;
    lock.lock()
        .map_err(|e| format!("cannot lock {}: {e}", lock_path.display()))?;
    // Cargo sets CARGO for the processes it runs; fall back to the cargo that built this crate.
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| env!("CARGO").into());
    let args = layout.build_args(&workspace().join("Cargo.toml"));
    let status = Command::new(&cargo)
        .args(&args)
        .status()
        .map_err(|e| format!("cannot start {}: {e}", Path::new(&cargo).display()))?;
    drop(lock);
    if !status.success() {
        return Err(format!("`cargo {}` failed ({status})", args.join(" ")));
    }
    Ok(layout.bin_dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_release_test_exe_builds_the_release_profile() {
        let tmp = target_root();
        let root = tmp.path();
        let exe = root.join("target/release/deps/closed_loop-0123abcd");
        let layout = BuildLayout::of_test_exe(&exe).unwrap();
        assert_eq!(layout.profile, "release");
        assert_eq!(layout.target_dir, root.join("target"));
        assert_eq!(layout.target, None);
        assert_eq!(layout.bin_dir, root.join("target/release"));
        let args = layout.build_args(Path::new("/w/Cargo.toml"));
        assert!(
            args.windows(2).any(|w| w == ["--profile", "release"]),
            "{args:?}"
        );
    }

    #[test]
    fn a_debug_test_exe_builds_the_dev_profile() {
        let tmp = target_root();
        let root = tmp.path();
        let layout = BuildLayout::of_test_exe(&root.join("target/debug/deps/t-1")).unwrap();
        assert_eq!(layout.profile, "dev");
        assert_eq!(layout.bin_dir, root.join("target/debug"));
    }

    #[test]
    fn a_cross_target_test_exe_keeps_its_triple() {
        let tmp = target_root();
        let root = tmp.path();
        let exe = root.join(format!("target/{COMPILED_TRIPLE}/debug/deps/t-1"));
        std::fs::create_dir_all(exe.parent().unwrap()).unwrap();
        let layout = BuildLayout::of_test_exe(&exe).unwrap();
        assert_eq!(layout.target_dir, root.join("target"));
        assert_eq!(layout.target.as_deref(), Some(COMPILED_TRIPLE));
        assert_eq!(
            layout.bin_dir,
            root.join(format!("target/{COMPILED_TRIPLE}/debug"))
        );
        let args = layout.build_args(Path::new("/w/Cargo.toml"));
        assert!(args.windows(2).any(|w| w == ["--target", COMPILED_TRIPLE]));
    }

    /// CI restores or pre-creates its target directory, so cargo never writes CACHEDIR.TAG
    /// there: the layout must not depend on it (it did, and CI ran `--target target`).
    #[test]
    fn a_target_dir_without_cachedir_tag_is_still_the_target_dir() {
        let root = tempfile::tempdir().unwrap();
        let exe = root.path().join("target/release/deps/cli-1");
        std::fs::create_dir_all(exe.parent().unwrap()).unwrap();
        let layout = BuildLayout::of_test_exe(&exe).unwrap();
        assert_eq!(layout.target_dir, root.path().join("target"));
        assert_eq!(layout.target, None);
        assert_eq!(layout.profile, "release");
        let args = layout.build_args(Path::new("/w/Cargo.toml"));
        assert!(!args.iter().any(|a| a == "--target"), "{args:?}");
    }

    #[test]
    fn an_exe_outside_deps_has_no_layout() {
        assert_eq!(
            BuildLayout::of_test_exe(Path::new("/usr/bin/keepsight")),
            None
        );
    }

    #[test]
    fn this_test_exe_is_laid_out_as_cargo_does() {
        let exe = std::env::current_exe().unwrap();
        let layout = BuildLayout::of_test_exe(&exe).unwrap();
        assert!(layout.bin_dir.join(".fingerprint").is_dir(), "{layout:?}");
        assert!(exe.starts_with(&layout.bin_dir));
    }

    /// No test takes a binary from the path cargo gives at compile time (the `CARGO_BIN_EXE`
    /// variables, followed by `_` and the binary's name): cargo builds only the
    /// test's own package's binaries for it, and `keepsight` hands subcommands to binaries of
    /// other packages (`keepsight-media`, `keepsight-bench`, the services), so such a test
    /// passes after a full build and fails on a fresh clone. Every test gets its binaries
    /// from [`binary`] or [`bin_dir`], which build them all.
    #[test]
    fn no_test_takes_a_binary_from_cargo_bin_exe() {
        let needle = ["CARGO", "_BIN_", "EXE_"].concat();
        let mut offenders = Vec::new();
        for top in ["crates", "services", "examples", "tests"] {
            visit_rs_files(&workspace().join(top), &mut |path, text| {
                if text.contains(&needle) {
                    offenders.push(path.display().to_string());
                }
            });
        }
        assert!(
            offenders.is_empty(),
            "use keepsight_test_support::binary instead of {needle}<name> in: {offenders:?}"
        );
    }

    fn visit_rs_files(dir: &Path, visit: &mut dyn FnMut(&Path, &str)) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            let Ok(kind) = entry.file_type() else {
                continue;
            };
            if kind.is_dir() && entry.file_name() != "target" {
                visit_rs_files(&path, visit);
            } else if kind.is_file()
                && path.extension().is_some_and(|e| e == "rs")
                && let Ok(text) = std::fs::read_to_string(&path)
            {
                visit(&path, &text);
            }
        }
    }

    /// A fresh directory with an empty `target/` in it.
    fn target_root() -> tempfile::TempDir {
        let root = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(root.path().join("target")).unwrap();
        root
    }
}

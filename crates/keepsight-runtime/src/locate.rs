//! Finding a keepsight binary: next to the running one, else on `PATH`; and, when one is
//! missing, the command that builds it for the profile the running binary was built with.

use std::path::Path;

/// Finds `binary` next to the running executable (the `keepsight` supervisor starting its
/// services, `keepsight bench` starting `keepsight-bench`, the bench starting `keepsight`),
/// else on `PATH`; a path with a directory is taken as given.
pub fn locate_binary(binary: &str) -> Option<std::path::PathBuf> {
    let candidate = Path::new(binary);
    if candidate.components().count() > 1 {
        return candidate.is_file().then(|| candidate.to_path_buf());
    }
    let beside = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|d| d.join(binary)))
        .filter(|p| p.is_file());
    beside.or_else(|| {
        std::env::var_os("PATH").and_then(|paths| {
            std::env::split_paths(&paths)
                .map(|d| d.join(binary))
                .find(|p| p.is_file())
        })
    })
}

/// What to do about a missing sibling binary, for the running executable: the `cargo build`
/// command of its own profile when it runs from a cargo target directory, else (an installed
/// package) to reinstall. Ends the "no executable `X` ..." lines.
pub fn build_hint() -> String {
    let exe = std::env::current_exe().unwrap_or_default();
    build_hint_for(&exe)
}

/// [`build_hint`] for an executable at `exe` (pure, for tests).
pub fn build_hint_for(exe: &Path) -> String {
    match cargo_profile_of(exe) {
        Some(profile) => format!("build it with `{}`", build_command(&profile)),
        None => format!(
            "it belongs with {} (reinstall the keepsight package; the test and bench tools, \
             keepsight-bench and keepsight-ipc-probe among them, come with keepsight-tools; \
             or put the workspace's binaries on PATH)",
            exe.display()
        ),
    }
}

/// The command that builds every workspace binary for cargo profile `profile`.
pub fn build_command(profile: &str) -> String {
    match profile {
        "dev" => "cargo build --workspace --bins".to_owned(),
        "release" => "cargo build --release --workspace --bins".to_owned(),
        other => format!("cargo build --profile {other} --workspace --bins"),
    }
}

/// The cargo profile of an executable laid out as cargo lays out its outputs
/// (`<target>[/<triple>]/<profile dir>/NAME`, the profile directory holding cargo's
/// `.fingerprint/`), or `None` when `exe` is not in a cargo target directory. (The target
/// directory's CACHEDIR.TAG does not tell: cargo writes it only when it creates the directory.)
fn cargo_profile_of(exe: &Path) -> Option<String> {
    let mut dir = exe.parent()?;
    if dir.file_name()? == "deps" || dir.file_name()? == "examples" {
        dir = dir.parent()?;
    }
    if !dir.join(".fingerprint").is_dir() {
        return None;
    }
    Some(match dir.file_name()?.to_str()? {
        "debug" => "dev".to_owned(),
        other => other.to_owned(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn target_dir() -> tempfile::TempDir {
        let tmp = tempfile::tempdir().unwrap();
        for profile in ["debug", "release", "x86_64-unknown-linux-gnu/bench"] {
            std::fs::create_dir_all(tmp.path().join("target").join(profile).join(".fingerprint"))
                .unwrap();
        }
        tmp
    }

    #[test]
    fn a_debug_binary_is_told_the_dev_build() {
        let tmp = target_dir();
        let hint = build_hint_for(&tmp.path().join("target/debug/keepsight"));
        assert_eq!(hint, "build it with `cargo build --workspace --bins`");
    }

    #[test]
    fn a_release_or_custom_profile_binary_is_told_its_own_profile() {
        let tmp = target_dir();
        let hint = build_hint_for(&tmp.path().join("target/release/keepsight"));
        assert_eq!(
            hint,
            "build it with `cargo build --release --workspace --bins`"
        );
        let hint = build_hint_for(&tmp.path().join("target/x86_64-unknown-linux-gnu/bench/k"));
        assert_eq!(
            hint,
            "build it with `cargo build --profile bench --workspace --bins`"
        );
    }

    #[test]
    fn an_installed_binary_is_told_to_reinstall() {
        let hint = build_hint_for(Path::new("/usr/bin/keepsight"));
        assert!(hint.contains("reinstall"), "{hint}");
        assert!(hint.contains("keepsight-tools"), "{hint}");
        assert!(!hint.contains("cargo"), "{hint}");
    }
}

//! Output files that are never seen half-written, and output directories that start clean
//! (the run directory's and the sweep's; the supervisor lists which files those are).
//!
//! Every output file is written to a temporary file in the same directory
//! (`.NAME.keepsight-tmp`), flushed to disk (`fsync`), then renamed over its final name, so a
//! reader sees the old file, the complete new one, or none, never a partial file, also when the
//! file system is full, read-only or the process dies mid-write. A failure names the file and
//! the reason and removes the temporary file.
//!
//! An output directory holds a manifest ([`MANIFEST`]) listing the files keepsight writes
//! there. Reusing the directory first removes exactly those files (and their temporary files)
//! and nothing else; a non-empty directory without a manifest is refused, since keepsight
//! cannot prove it wrote what is in it.

use std::io::Write;
use std::path::{Component, Path, PathBuf};

/// Name of the manifest in an output directory.
pub const MANIFEST: &str = ".keepsight-outputs";

/// First line of a manifest.
const MANIFEST_HEADER: &str = "# keepsight output manifest v1: files keepsight writes in this directory; \
     a later run or sweep with the same --out removes them first";

/// Why an output could not be written or an output directory not used.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// Writing (or renaming into place) failed: a full or read-only file system, permissions.
    #[error("{}: cannot write: {reason}", path.display())]
    Write {
        /// The file that could not be written (its final name).
        path: PathBuf,
        /// What the operating system said.
        reason: String,
    },
    /// The directory cannot be used as an output directory (bad input).
    #[error("{}: {reason}", path.display())]
    Refused {
        /// The output directory.
        path: PathBuf,
        /// Why, and what to do.
        reason: String,
    },
}

impl OutputError {
    fn write(path: &Path, e: impl std::fmt::Display) -> Self {
        OutputError::Write {
            path: path.to_owned(),
            reason: e.to_string(),
        }
    }
}

/// The temporary file `path` is written to before it is renamed into place.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!(".{name}.keepsight-tmp"))
}

/// Writes `path` through `write` (given a buffered writer) to a temporary file, syncs it and
/// renames it over `path`. On failure the temporary file is removed and `path` is untouched.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), OutputError> {
    let tmp = temp_path(path);
    let result = (|| -> std::io::Result<()> {
        let file = std::fs::File::create(&tmp)?;
        let mut out = std::io::BufWriter::new(file);
        write(&mut out)?;
        let file = out.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(OutputError::write(path, e));
    }
    // Make the rename itself durable; a directory that cannot be synced is not an error.
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
        && let Ok(d) = std::fs::File::open(dir)
    {
        let _ = d.sync_all();
    }
    Ok(())
}

/// [`write_atomic`] with the whole content at hand.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    write_atomic(path, |w| w.write_all(bytes))
}

/// Whether `entry` is a path keepsight may list in a manifest: relative, plain components only
/// (no `..`, no root), and one of `allowed`.
fn allowed_entry(entry: &str, allowed: &[String]) -> bool {
    allowed.iter().any(|a| a == entry)
        && Path::new(entry)
            .components()
            .all(|c| matches!(c, Component::Normal(_)))
}

/// Makes `dir` ready to receive the outputs `names` (paths relative to `dir`, e.g.
/// `summary.json`, `logs/camera.log`):
/// - creates it (and the parents of every name) when missing;
/// - when it holds a manifest, removes every file the manifest lists that is also in
///   `known` (all names keepsight ever writes there, so a run may reuse a sweep's directory)
///   and their temporary files, never following a symlink and never removing anything else;
/// - refuses a non-empty directory without a manifest;
/// - writes the manifest listing `names`, before any output, so a run that dies later
///   still leaves a directory the next run can clean.
pub fn prepare_dir(dir: &Path, names: &[String], known: &[String]) -> Result<(), OutputError> {
    match std::fs::symlink_metadata(dir) {
        Ok(_) if !dir.is_dir() => {
            return Err(OutputError::Refused {
                path: dir.to_owned(),
                reason: "is not a directory; choose a new or an empty directory for --out".into(),
            });
        }
        Ok(_) => clean_dir(dir, known)?,
        Err(_) => std::fs::create_dir_all(dir).map_err(|e| OutputError::write(dir, e))?,
    }
    for name in names {
        if let Some(parent) = Path::new(name)
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
        {
            let sub = dir.join(parent);
            std::fs::create_dir_all(&sub).map_err(|e| OutputError::write(&sub, e))?;
        }
    }
    let mut text = format!("{MANIFEST_HEADER}\n");
    for name in names {
        text.push_str(name);
        text.push('\n');
    }
    write_bytes_atomic(&dir.join(MANIFEST), text.as_bytes())
}

/// Removes what an earlier manifest lists (see [`prepare_dir`]); refuses a non-empty
/// directory without one.
fn clean_dir(dir: &Path, known: &[String]) -> Result<(), OutputError> {
    let manifest = dir.join(MANIFEST);
    let text = match std::fs::read_to_string(&manifest) {
        Ok(t) if t.starts_with(MANIFEST_HEADER) => t,
        Ok(_) => {
            return Err(OutputError::Refused {
                path: manifest,
                reason: "is not a keepsight output manifest; choose another --out".into(),
            });
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let empty = std::fs::read_dir(dir)
                .map_err(|e| OutputError::write(dir, e))?
                .next()
                .is_none();
            return if empty {
                Ok(())
            } else {
                Err(OutputError::Refused {
                    path: dir.to_owned(),
                    reason: format!(
                        "--out is not empty and holds no {MANIFEST} (keepsight did not write \
                         it), so keepsight will not write or delete anything there; choose a \
                         new or an empty directory"
                    ),
                })
            };
        }
        Err(e) => return Err(OutputError::write(&manifest, e)),
    };
    let mut parents = Vec::new();
    for entry in text.lines().skip(1).filter(|l| allowed_entry(l, known)) {
        let path = dir.join(entry);
        for p in [temp_path(&path), path] {
            // A symlink is removed itself, never what it points to; directories are kept.
            if std::fs::symlink_metadata(&p).is_ok_and(|m| !m.is_dir()) {
                std::fs::remove_file(&p).map_err(|e| OutputError::Write {
                    path: p.clone(),
                    reason: format!("cannot remove this output of an earlier run: {e}"),
                })?;
            }
        }
        if let Some(parent) = Path::new(entry)
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
        {
            parents.push(dir.join(parent));
        }
    }
    // Sub-directories keepsight created (logs/) go when they are empty; `remove_dir` does not
    // remove a directory that still holds something.
    for p in parents {
        let _ = std::fs::remove_dir(p);
    }
    Ok(())
}

/// Writes a rendered SVG to `path` through a temporary file renamed into place
/// ([`write_atomic`]), so no reader sees half a figure.
pub fn save_svg(path: &Path, svg: &str) -> Result<(), crate::plot::PlotError> {
    write_bytes_atomic(path, svg.as_bytes()).map_err(|e| crate::plot::PlotError {
        path: path.display().to_string(),
        reason: match e {
            OutputError::Write { reason, .. } | OutputError::Refused { reason, .. } => reason,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: &[&str]) -> Vec<String> {
        n.iter().map(|s| s.to_string()).collect()
    }

    fn known() -> Vec<String> {
        names(&["a.csv", "b.json", "logs/x.log"])
    }

    #[test]
    fn a_failed_write_leaves_neither_a_partial_file_nor_the_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.csv");
        std::fs::write(&path, "old\n").unwrap();
        let err = write_atomic(&path, |w| {
            w.write_all(b"half a row")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert!(
            err.to_string().contains("a.csv: cannot write: disk full"),
            "{err}"
        );
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old\n");
        assert!(!temp_path(&path).exists());
        write_bytes_atomic(&path, b"new\n").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new\n");
        assert!(!temp_path(&path).exists());
    }

    #[test]
    fn reuse_removes_only_listed_known_files() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        prepare_dir(&out, &names(&["a.csv", "logs/x.log"]), &known()).unwrap();
        std::fs::write(out.join("a.csv"), "1").unwrap();
        std::fs::write(out.join("logs/x.log"), "1").unwrap();
        std::fs::write(temp_path(&out.join("a.csv")), "partial").unwrap();
        std::fs::write(out.join("notes.txt"), "mine").unwrap();
        let outside = dir.path().join("victim");
        std::fs::write(&outside, "keep").unwrap();
        // A hostile manifest entry and a symlink in place of an output.
        let mut m = std::fs::read_to_string(out.join(MANIFEST)).unwrap();
        m.push_str("../victim\nnotes.txt\nb.json\n");
        std::fs::write(out.join(MANIFEST), m).unwrap();
        std::os::unix::fs::symlink(&outside, out.join("b.json")).unwrap();
        prepare_dir(&out, &names(&["b.json"]), &known()).unwrap();
        assert!(!out.join("a.csv").exists());
        assert!(!temp_path(&out.join("a.csv")).exists());
        assert!(!out.join("logs").exists());
        assert!(std::fs::symlink_metadata(out.join("b.json")).is_err());
        assert_eq!(std::fs::read_to_string(&outside).unwrap(), "keep");
        assert_eq!(
            std::fs::read_to_string(out.join("notes.txt")).unwrap(),
            "mine"
        );
    }

    #[test]
    fn a_non_empty_directory_without_a_manifest_is_refused_and_untouched() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.csv"), "user data").unwrap();
        let err = prepare_dir(dir.path(), &names(&["a.csv"]), &known()).unwrap_err();
        assert!(matches!(err, OutputError::Refused { .. }), "{err}");
        assert!(err.to_string().contains(MANIFEST), "{err}");
        assert_eq!(
            std::fs::read_to_string(dir.path().join("a.csv")).unwrap(),
            "user data"
        );
        assert!(!dir.path().join(MANIFEST).exists());
    }
}

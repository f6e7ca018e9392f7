//! `keepsight calibrate --out FILE`: what may be replaced, checked before calibrating, and
//! the fragment written to a temporary file next to it, synced and renamed into place.
//!
//! - A missing `FILE` is created.
//! - A `FILE` calibrate wrote (it starts with [`FRAGMENT_HEADER`] and holds only the keys of
//!   the fragment) is replaced.
//! - Any other `FILE` is replaced only with `--force`, and never when it is a TOML document
//!   holding more than the keys calibrate writes (another table such as `[plant]`, or
//!   another `[camera]` key such as `backend`): that is a config, and replacing it would lose
//!   them. A directory, a device or anything else not a regular file is never replaced.

use crate::CalibError;
use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

/// The first line of every fragment calibrate writes; marks a file as calibrate's own.
pub const FRAGMENT_HEADER: &str = "# Camera calibration by `keepsight calibrate`";

/// The `[camera]` keys a fragment holds.
pub const FRAGMENT_KEYS: [&str; 7] = [
    "width_px",
    "height_px",
    "fx_px",
    "fy_px",
    "cx_px",
    "cy_px",
    "distortion",
];

/// Largest existing file that is read to judge whether it may be replaced, bytes; a bigger
/// one is far bigger than any fragment or config and is left alone.
pub const MAX_EXISTING_BYTES: u64 = 1 << 20;

/// What an existing `--out` file holds, as far as replacing it goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Existing {
    /// A fragment calibrate wrote: replaced without asking.
    Ours,
    /// Not calibrate's, but nothing a fragment would not replace (no TOML, or only keys the
    /// fragment writes): replaced with `--force`.
    Replaceable,
    /// A TOML document with keys the fragment does not hold (named): never replaced.
    Config(Vec<String>),
}

/// Judges an existing file's text.
pub fn classify(text: &str) -> Existing {
    let Ok(doc) = text.parse::<toml::Table>() else {
        return Existing::Replaceable;
    };
    let mut foreign = Vec::new();
    for (key, value) in &doc {
        match (key.as_str(), value.as_table()) {
            ("camera", Some(camera)) => foreign.extend(
                camera
                    .keys()
                    .filter(|k| !FRAGMENT_KEYS.contains(&k.as_str()))
                    .map(|k| format!("camera.{k}")),
            ),
            (_, Some(_)) => foreign.push(format!("[{key}]")),
            _ => foreign.push(key.clone()),
        }
    }
    match (foreign.is_empty(), text.starts_with(FRAGMENT_HEADER)) {
        (false, _) => Existing::Config(foreign),
        (true, true) => Existing::Ours,
        (true, false) => Existing::Replaceable,
    }
}

/// Why `path` must be left alone (with `--force` or not), or `None` when it is missing or
/// may be replaced.
fn refusal(path: &Path, force: bool) -> Result<Option<String>, CalibError> {
    let meta = match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(write_error(path, &e)),
        Ok(meta) => meta,
    };
    if meta.file_type().is_symlink() {
        return Ok((!force).then(|| {
            "is a symlink, not a file calibrate wrote; pass --force to replace the link".to_owned()
        }));
    }
    if !meta.is_file() {
        return Ok(Some(
            "exists and is not a regular file; name a file to write".into(),
        ));
    }
    if meta.len() > MAX_EXISTING_BYTES {
        return Ok(Some(format!(
            "exists and is {} bytes, not a [camera] fragment; name a new file",
            meta.len()
        )));
    }
    let bytes = std::fs::read(path).map_err(|e| write_error(path, &e))?;
    Ok(match classify(&String::from_utf8_lossy(&bytes)) {
        Existing::Ours => None,
        Existing::Replaceable if force => None,
        Existing::Replaceable => Some(
            "exists and was not written by keepsight calibrate; pass --force to replace it".into(),
        ),
        Existing::Config(keys) => Some(format!(
            "is a config with more than the [camera] fragment ({}{}); calibrate never replaces \
             one, even with --force: write the fragment to a new file and copy its keys into \
             this config's [camera] table",
            keys.iter().take(8).cloned().collect::<Vec<_>>().join(", "),
            if keys.len() > 8 { ", ..." } else { "" }
        )),
    })
}

fn write_error(path: &Path, e: &std::io::Error) -> CalibError {
    CalibError::OutWrite {
        path: path.to_owned(),
        reason: e.to_string(),
    }
}

/// An `--out` file checked and opened before calibrating: its temporary file
/// (`.NAME.keepsight-tmp` next to it) exists and is writable. Dropped without
/// [`OutFile::commit`], it removes the temporary file and leaves `FILE` as it was.
#[derive(Debug)]
pub struct OutFile {
    path: PathBuf,
    tmp: PathBuf,
    file: Option<std::fs::File>,
    force: bool,
    committed: bool,
}

impl OutFile {
    /// Checks that `path` may be written (see the module documentation) and creates its
    /// temporary file, so that a refused or unwritable `--out` fails before any view is
    /// searched.
    pub fn prepare(path: &Path, force: bool) -> Result<Self, CalibError> {
        if let Some(reason) = refusal(path, force)? {
            return Err(CalibError::OutRefused {
                path: path.to_owned(),
                reason,
            });
        }
        let name = path
            .file_name()
            .ok_or_else(|| CalibError::OutRefused {
                path: path.to_owned(),
                reason: "names no file".into(),
            })?
            .to_string_lossy();
        let tmp = path.with_file_name(format!(".{name}.keepsight-tmp"));
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .mode(0o644)
            .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
            .open(&tmp)
            .map_err(|e| write_error(path, &e))?;
        Ok(OutFile {
            path: path.to_owned(),
            tmp,
            file: Some(file),
            force,
            committed: false,
        })
    }

    /// The `--out` path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `text`, syncs it and renames it over `FILE`, after checking once more that
    /// nothing appeared there meanwhile that must not be replaced.
    pub fn commit(mut self, text: &str) -> Result<(), CalibError> {
        let mut file = self.file.take().expect("committed once");
        file.write_all(text.as_bytes())
            .and_then(|()| file.sync_all())
            .map_err(|e| write_error(&self.path, &e))?;
        drop(file);
        if let Some(reason) = refusal(&self.path, self.force)? {
            return Err(CalibError::OutRefused {
                path: self.path.clone(),
                reason: format!("appeared while calibrating and {reason}"),
            });
        }
        std::fs::rename(&self.tmp, &self.path).map_err(|e| write_error(&self.path, &e))?;
        self.committed = true;
        if let Some(dir) = self.path.parent().filter(|d| !d.as_os_str().is_empty()) {
            let _ = std::fs::File::open(dir).and_then(|d| d.sync_all());
        }
        Ok(())
    }
}

impl Drop for OutFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fragment_is_ours_a_config_is_not() {
        let ours = format!("{FRAGMENT_HEADER} from x\n[camera]\nwidth_px = 640\nfx_px = 1.0\n");
        assert_eq!(classify(&ours), Existing::Ours);
        assert_eq!(
            classify("[camera]\nwidth_px = 640\n"),
            Existing::Replaceable
        );
        assert_eq!(classify("not toml = = ="), Existing::Replaceable);
        assert_eq!(classify(""), Existing::Replaceable);
        let config = format!("{FRAGMENT_HEADER}\n[camera]\nbackend = \"v4l2\"\n[plant]\nx = 1\n");
        assert_eq!(
            classify(&config),
            Existing::Config(vec!["camera.backend".into(), "[plant]".into()])
        );
        assert_eq!(
            classify("seed = 3\n"),
            Existing::Config(vec!["seed".into()])
        );
    }
}

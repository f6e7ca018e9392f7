//! Which emulator made a port link: a record next to the link, `.NAME.keepsight-emulator`,
//! holding the emulator's process id, that process's start time (so a reused process id
//! does not count) and the pseudo-terminal the link points at. A killed emulator leaves its
//! link and record behind; the next one removes them only when the record proves they are
//! an emulator's (a regular file of this user, naming the link's target) and its process
//! is gone. Nothing else is ever removed.

use std::io::{self, Read, Write};
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// The longest record read, bytes (a record is one short line).
const MAX_RECORD: u64 = 512;
const TAG: &str = "keepsight-motor-emulator";

/// The record of the emulator process that made a link.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Owner {
    /// Process id.
    pub pid: u32,
    /// The process's start time, clock ticks after boot (`/proc/PID/stat` field 22).
    pub start_ticks: u64,
    /// The pseudo-terminal the link points at.
    pub device: PathBuf,
}

/// The record's path for `link`: `.NAME.keepsight-emulator` in the link's directory.
pub fn record_path(link: &Path) -> PathBuf {
    let name = link
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    link.with_file_name(format!(".{name}.keepsight-emulator"))
}

/// The start time of process `pid`, `None` when it does not exist.
fn start_ticks(pid: &str) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // `pid (comm) state ppid ...`: comm may hold spaces and parentheses, so count the
    // fields after its last `)`; starttime is field 22, the 20th after comm.
    let after = stat.get(stat.rfind(')')? + 1..)?;
    after.split_whitespace().nth(19)?.parse().ok()
}

impl Owner {
    /// This process, linking `device`.
    pub fn me(device: &Path) -> io::Result<Owner> {
        Ok(Owner {
            pid: std::process::id(),
            start_ticks: start_ticks("self")
                .ok_or_else(|| io::Error::other("cannot read /proc/self/stat"))?,
            device: device.to_owned(),
        })
    }

    /// Whether the process that wrote the record still runs.
    pub fn alive(&self) -> bool {
        start_ticks(&self.pid.to_string()) == Some(self.start_ticks)
    }

    fn encode(&self) -> String {
        format!(
            "{TAG} pid={} start={} device={}\n",
            self.pid,
            self.start_ticks,
            self.device.display()
        )
    }

    fn parse(text: &str) -> Option<Owner> {
        let rest = text
            .strip_suffix('\n')?
            .strip_prefix(TAG)?
            .strip_prefix(" pid=")?;
        let (pid, rest) = rest.split_once(" start=")?;
        let (start, device) = rest.split_once(" device=")?;
        Some(Owner {
            pid: pid.parse().ok()?,
            start_ticks: start.parse().ok()?,
            device: PathBuf::from(device),
        })
    }
}

/// The record at `path` when it is one: a regular file (not followed through a symlink) of
/// this user that parses. `Ok(None)` when there is none or it is not a record.
pub fn read(path: &Path) -> io::Result<Option<Owner>> {
    let file = match std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(path)
    {
        Ok(f) => f,
        Err(e) if e.kind() == io::ErrorKind::NotFound || e.raw_os_error() == Some(libc::ELOOP) => {
            return Ok(None);
        }
        Err(e) => return Err(e),
    };
    let meta = file.metadata()?;
    // SAFETY: geteuid has no preconditions.
    if !meta.is_file() || meta.uid() != unsafe { libc::geteuid() } {
        return Ok(None);
    }
    let mut text = String::new();
    if file.take(MAX_RECORD).read_to_string(&mut text).is_err() {
        return Ok(None);
    }
    Ok(Owner::parse(&text))
}

/// Writes `owner`'s record at `path`, which must not exist (never through a symlink).
pub fn write(path: &Path, owner: &Owner) -> io::Result<()> {
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o644)
        .open(path)?;
    file.write_all(owner.encode().as_bytes())?;
    file.sync_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_round_trips_and_names_a_live_process() {
        let me = Owner::me(Path::new("/dev/pts/7")).unwrap();
        assert!(me.alive());
        assert_eq!(Owner::parse(&me.encode()), Some(me.clone()));
        let reused = Owner {
            start_ticks: me.start_ticks + 1,
            ..me.clone()
        };
        assert!(
            !reused.alive(),
            "the same pid with another start time is another process"
        );
        assert_eq!(Owner::parse("someone else's file\n"), None);
        assert_eq!(
            record_path(Path::new("/tmp/keepsight-hil-arduino.tty")),
            Path::new("/tmp/.keepsight-hil-arduino.tty.keepsight-emulator")
        );
    }

    #[test]
    fn only_this_users_regular_file_is_read_and_never_through_a_symlink() {
        let dir = tempfile::tempdir().unwrap();
        let rec = dir.path().join(".x.keepsight-emulator");
        let me = Owner::me(Path::new("/dev/pts/7")).unwrap();
        write(&rec, &me).unwrap();
        assert_eq!(read(&rec).unwrap(), Some(me.clone()));
        assert!(
            write(&rec, &me).is_err(),
            "an existing record is not overwritten"
        );
        let link = dir.path().join(".y.keepsight-emulator");
        std::os::unix::fs::symlink(&rec, &link).unwrap();
        assert_eq!(read(&link).unwrap(), None);
        assert!(write(&link, &me).is_err());
        assert_eq!(std::fs::read_to_string(&rec).unwrap(), me.encode());
    }
}

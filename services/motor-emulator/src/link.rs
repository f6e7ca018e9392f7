//! The emulator's serial port: a pseudo-terminal whose slave is symlinked at a stable path
//! (the path the driver opens, as it would open a udev `/dev/serial/by-id/...` name), with
//! a record of the emulator that made it ([`owner`]). Dropping the link closes the pair and
//! removes the symlink and its record, like an unplugged USB adapter; restoring it makes a
//! new pair and links it at the same path. A killed emulator's link and record are removed
//! by the next emulator ([`clear_stale`]).

pub mod owner;

use serialport::{SerialPort, TTYPort};
use std::io::{self, Read, Write};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Why the stable path cannot be used.
#[derive(Debug)]
pub struct PathInUse(pub String);

/// Makes `path` free to link: absent already, or the link and record a killed emulator left
/// (the record names the link's target and a process that is gone), which are removed.
/// Anything else (a file, another user's link, a link no record claims, a live emulator's)
/// is refused and left as it is.
pub fn clear_stale(path: &Path) -> Result<(), PathInUse> {
    let in_use = |why: String| {
        PathInUse(format!(
            "{}: {why}; choose another motor.port",
            path.display()
        ))
    };
    let meta = match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => return clear_stale_record(path),
        Err(e) => return Err(PathInUse(format!("{}: {e}", path.display()))),
        Ok(m) => m,
    };
    // SAFETY: geteuid has no preconditions.
    if !meta.file_type().is_symlink() || meta.uid() != unsafe { libc::geteuid() } {
        return Err(in_use(
            "exists and is not a link this user's emulator made".into(),
        ));
    }
    let target = std::fs::read_link(path).unwrap_or_default();
    let record = owner::record_path(path);
    let claim = owner::read(&record).map_err(|e| in_use(format!("{}: {e}", record.display())))?;
    match claim {
        Some(o) if o.device == target && o.alive() => Err(in_use(format!(
            "in use by keepsight-motor-emulator (pid {})",
            o.pid
        ))),
        Some(o) if o.device == target => {
            std::fs::remove_file(path).map_err(|e| in_use(format!("cannot remove: {e}")))?;
            std::fs::remove_file(&record)
                .map_err(|e| in_use(format!("{}: {e}", record.display())))?;
            tracing::info!(link = %path.display(), pid = o.pid, "removed the port link a killed emulator left");
            Ok(())
        }
        _ => Err(in_use(format!(
            "is a symlink to {} that no keepsight-motor-emulator record claims",
            target.display()
        ))),
    }
}

/// A record without its link (an emulator killed between writing the two): removed when
/// its process is gone; a live one's is refused.
fn clear_stale_record(path: &Path) -> Result<(), PathInUse> {
    let record = owner::record_path(path);
    let in_use = |why: String| PathInUse(format!("{}: {why}", record.display()));
    match owner::read(&record).map_err(|e| in_use(e.to_string()))? {
        Some(o) if o.alive() => Err(in_use(format!(
            "keepsight-motor-emulator (pid {}) is linking {}",
            o.pid,
            path.display()
        ))),
        Some(_) => std::fs::remove_file(&record).map_err(|e| in_use(e.to_string())),
        None if std::fs::symlink_metadata(&record).is_ok() => Err(in_use(
            "exists and is not a record this user's emulator wrote; remove it".into(),
        )),
        None => Ok(()),
    }
}

/// A live pseudo-terminal linked at the stable path.
pub struct PtyLink {
    master: TTYPort,
    slave_name: PathBuf,
    link: PathBuf,
    owner: owner::Owner,
    host_open: bool,
    host_opened: bool,
}

impl PtyLink {
    /// Opens a pair and links its slave at `link` (replacing only a killed emulator's link,
    /// see [`clear_stale`]), its record written first.
    pub fn open(link: &Path) -> io::Result<PtyLink> {
        clear_stale(link)
            .map_err(|PathInUse(m)| io::Error::new(io::ErrorKind::AlreadyExists, m))?;
        // The slave end is closed right away: the driver opens it by the link, with the
        // exclusive access a real port gets.
        let (mut master, slave) = TTYPort::pair().map_err(io::Error::other)?;
        master
            .set_timeout(Duration::from_millis(1))
            .map_err(io::Error::other)?;
        let slave_name = PathBuf::from(
            slave
                .name()
                .ok_or_else(|| io::Error::other("pseudo-terminal has no name"))?,
        );
        if let Some(dir) = link.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let me = owner::Owner::me(&slave_name)?;
        let record = owner::record_path(link);
        owner::write(&record, &me)?;
        if let Err(e) = std::os::unix::fs::symlink(&slave_name, link) {
            std::fs::remove_file(&record).ok();
            return Err(e);
        }
        drop(slave);
        Ok(PtyLink {
            master,
            slave_name,
            link: link.to_owned(),
            owner: me,
            host_open: false,
            host_opened: false,
        })
    }

    /// Whether a host opened the port since the last call (it had no host before): an
    /// Arduino's DTR line resets the board then.
    pub fn take_host_opened(&mut self) -> bool {
        std::mem::take(&mut self.host_opened)
    }

    fn host(&mut self, open: bool) {
        self.host_opened |= open && !self.host_open;
        self.host_open = open;
    }

    /// Reads what the host sent (waits at most about 1 ms); empty when nothing came or no
    /// host has the port open (the master then reports a hang-up).
    pub fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self.master.read(buf) {
            Ok(n) => {
                self.host(true);
                Ok(n)
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut
                        | io::ErrorKind::WouldBlock
                        | io::ErrorKind::Interrupted
                ) =>
            {
                self.host(true);
                Ok(0)
            }
            Err(e)
                if matches!(e.kind(), io::ErrorKind::BrokenPipe | io::ErrorKind::Other)
                    || e.raw_os_error() == Some(libc::EIO) =>
            {
                // No host: nobody has the slave open.
                self.host(false);
                std::thread::sleep(Duration::from_millis(1));
                Ok(0)
            }
            Err(e) => Err(e),
        }
    }

    /// Sends bytes to the host.
    pub fn write(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.master.write_all(bytes)?;
        self.master.flush()
    }

    /// The baud rate the host configured on the line (Linux answers a termios query on the
    /// master with the slave's settings).
    pub fn host_baud(&self) -> Option<u32> {
        self.master.baud_rate().ok()
    }

    /// The pseudo-terminal device, e.g. `/dev/pts/3`.
    pub fn device(&self) -> &Path {
        &self.slave_name
    }
}

impl Drop for PtyLink {
    fn drop(&mut self) {
        // Remove the link and its record only while they are still this pair's.
        if std::fs::read_link(&self.link).is_ok_and(|t| t == self.slave_name)
            && let Err(e) = std::fs::remove_file(&self.link)
        {
            tracing::warn!(link = %self.link.display(), error = %e, "cannot remove the port link");
        }
        let record = owner::record_path(&self.link);
        if owner::read(&record).is_ok_and(|o| o.as_ref() == Some(&self.owner))
            && let Err(e) = std::fs::remove_file(&record)
        {
            tracing::warn!(record = %record.display(), error = %e, "cannot remove the port link's record");
        }
    }
}

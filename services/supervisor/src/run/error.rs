//! Why a run could not be carried out, each with its cause kept as the error's `source`, and
//! which exit code each means ([`RunError::is_bad_input`]).

use crate::output::OutputError;
use crate::run::report::Summary;
use keepsight_config::ConfigError;
use keepsight_ipc::{IpcError, signals};
use std::path::PathBuf;

pub use keepsight_runtime::process::NotReady;

/// Why a run could not be carried out.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad config or arguments: exit code 2.
    #[error(transparent)]
    BadInput(#[from] ConfigError),
    /// A service rejected its input at start (it exited with code 2): exit code 2, with the
    /// service's own line.
    #[error("{}: rejected by {program}: {line}", config.display())]
    ServiceRejected {
        /// The config file the run was given.
        config: PathBuf,
        /// The service's executable name.
        program: String,
        /// What the service said (its log's last line, without its prefix).
        line: String,
    },
    /// The IPC base directory cannot be used (`KEEPSIGHT_IPC_DIR` too long, another user's,
    /// not private): exit code 2. Its message names where the path comes from.
    #[error(transparent)]
    IpcBase(IpcError),
    /// `--out` cannot be used (foreign, or not writable): exit code 2 for a refused
    /// directory, 1 for one that cannot be written.
    #[error(transparent)]
    OutDir(OutputError),
    /// Shared memory could not be set up or read (exit code 1).
    #[error("{context}")]
    Ipc {
        /// What the supervisor was doing.
        context: &'static str,
        /// The transport's error.
        #[source]
        source: IpcError,
    },
    /// The run token could not be drawn from the operating system (exit code 1).
    #[error("cannot create the run token")]
    Token(#[source] std::io::Error),
    /// A service could not be started at all (exit code 1).
    #[error("cannot start {service} ({})", program.display())]
    Spawn {
        /// The service's name.
        service: &'static str,
        /// Its executable.
        program: PathBuf,
        /// Why the operating system refused.
        #[source]
        source: std::io::Error,
    },
    /// A service started but did not become ready (exit code 1).
    #[error("service {service} {why}: {last_line}")]
    NotReady {
        /// The service's name.
        service: &'static str,
        /// Why.
        why: NotReady,
        /// The last line of its log (why it stopped, in its own words).
        last_line: String,
    },
    /// The config cannot run in process (a camera that needs a device or file, an
    /// unreadable goal-features file): exit code 2.
    #[error("{}", config.display())]
    InProcessRejected {
        /// The config file.
        config: PathBuf,
        /// Why.
        #[source]
        source: keepsight_engine::EngineError,
    },
    /// The in-process closed loop failed (exit code 1).
    #[error("the in-process closed loop failed")]
    Engine(#[source] keepsight_engine::EngineError),
    /// `--record`: the recording could not be started (exit code 1).
    #[error(transparent)]
    Recording(#[from] keepsight_mcap::WriteError),
    /// `--live`: the live view could not be started (exit code 1).
    #[error(transparent)]
    Live(#[from] keepsight_live::LiveError),
    /// A stop signal (SIGINT/SIGTERM/SIGHUP) arrived while the services were starting:
    /// they were stopped and the shared memory removed; nothing was recorded, so nothing is
    /// written. Exit code 128 + the signal.
    #[error("stopped by {} during start-up; nothing was recorded", signals::signal_name(*.0))]
    Interrupted(libc::c_int),
    /// The run ended but some files of the run directory could not be written (full or
    /// read-only disk): exit code 1. The others were written completely.
    #[error("{}", .failed.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))]
    OutputsIncomplete {
        /// The run's summary (written to `summary.json` unless that failed too).
        summary: Box<Summary>,
        /// The files that could not be written, with why.
        failed: Vec<OutputError>,
    },
}

impl RunError {
    /// An IPC failure while doing `context`.
    pub fn ipc(context: &'static str) -> impl FnOnce(IpcError) -> RunError {
        move |source| RunError::Ipc { context, source }
    }

    /// Whether this is bad input (exit code 2) rather than a failure while running (1).
    pub fn is_bad_input(&self) -> bool {
        match self {
            RunError::BadInput(_)
            | RunError::ServiceRejected { .. }
            | RunError::IpcBase(_)
            | RunError::InProcessRejected { .. } => true,
            RunError::OutDir(e) => matches!(e, OutputError::Refused { .. }),
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error as _;

    #[test]
    fn the_cause_is_kept_as_the_source() {
        let io = std::io::Error::from(std::io::ErrorKind::PermissionDenied);
        let e = RunError::Spawn {
            service: "camera",
            program: "/x/keepsight-camera".into(),
            source: io,
        };
        assert_eq!(e.to_string(), "cannot start camera (/x/keepsight-camera)");
        assert!(e.source().unwrap().to_string().contains("ermission denied"));
        assert!(!e.is_bad_input());
        let refused = RunError::OutDir(OutputError::Refused {
            path: "/home/u".into(),
            reason: "not keepsight's".into(),
        });
        assert!(refused.is_bad_input());
    }
}

//! Errors of the IPC layer. Every message names the topic (or the namespace) and says what
//! to do about it.

/// What can go wrong talking to iceoryx2.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The run id cannot be used as a file name prefix.
    #[error("run id `{run_id}` is invalid: {reason}")]
    InvalidRunId {
        /// The rejected run id.
        run_id: String,
        /// Why it was rejected.
        reason: String,
    },
    /// The topic exists with a different message type or layout (another build).
    #[error(
        "topic `{topic}`: the running service carries a different message type or layout than this \
         process expects ({expected}, {size_bytes} bytes); every process of a run must come from the \
         same keepsight build: rebuild and restart all services"
    )]
    TypeMismatch {
        /// The topic name.
        topic: String,
        /// Type name (and user-header name for frames) this process expects.
        expected: String,
        /// Size of the expected payload type, bytes.
        size_bytes: usize,
    },
    /// A second publisher tried to open a single-publisher topic.
    #[error(
        "topic `{topic}` admits exactly one publisher (plus one spare slot for its restart) and both \
         are taken in run namespace `{run_id}`: stop the other command source (controller or \
         teleop) or use another run id"
    )]
    SecondPublisher {
        /// The topic name.
        topic: String,
        /// The run namespace.
        run_id: String,
    },
    /// Processes of one run were built against different iceoryx2 versions or message contracts.
    #[error(
        "run namespace `{run_id}`: {what} differs between processes (namespace has {theirs}, this \
         process has {ours}); every process of a run must come from the same keepsight build"
    )]
    VersionMismatch {
        /// The run namespace.
        run_id: String,
        /// "iceoryx2 version" or "message contract".
        what: &'static str,
        /// The value recorded in the namespace.
        theirs: String,
        /// This process's value.
        ours: String,
    },
    /// The run credentials handed over in the environment are malformed.
    #[error(
        "{variable}: {reason} (it is set by `keepsight run`; unset it to run outside a supervised run)"
    )]
    BadCredentials {
        /// The environment variable.
        variable: &'static str,
        /// What is wrong with its value.
        reason: String,
    },
    /// A frame does not fit the loan the frame publisher was created for.
    #[error(
        "topic `{topic}`: frame of {requested_bytes} bytes exceeds the {max_bytes}-byte frame size the publisher was created with"
    )]
    FrameTooLarge {
        /// The topic name.
        topic: String,
        /// Requested payload length.
        requested_bytes: usize,
        /// Maximum payload length.
        max_bytes: usize,
    },
    /// Any other iceoryx2 failure, with the operation that failed.
    #[error("topic `{topic}`: {operation} failed: {detail}")]
    Port {
        /// The topic (or `node` / `waitset`).
        topic: String,
        /// What was being done, e.g. "open service", "send".
        operation: &'static str,
        /// iceoryx2's error.
        detail: String,
    },
    /// The base directory of the run namespaces cannot be used safely. The message names
    /// where its path comes from (`KEEPSIGHT_IPC_DIR`, or the default when it is not set).
    #[error(
        "IPC base directory {path}{} {reason}: {}",
        origin.describe(),
        base_dir_fix(*origin)
    )]
    BaseDir {
        /// The base directory.
        path: String,
        /// Where the path comes from.
        origin: crate::base_dir::BaseOrigin,
        /// Why it was refused.
        reason: String,
    },
    /// A path in the namespace's place is not provably keepsight's: it was left alone.
    #[error("run namespace `{run_id}`: left {path} alone: {reason}")]
    NotOurs {
        /// The run namespace.
        run_id: String,
        /// The path left alone.
        path: String,
        /// Why it is not provably keepsight's.
        reason: String,
    },
    /// A file-system operation on the namespace failed.
    #[error("run namespace `{run_id}`: {operation} {path}: {source}")]
    Io {
        /// The run namespace.
        run_id: String,
        /// What was being done.
        operation: &'static str,
        /// The path involved.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
}

/// What to do about an unusable base directory, by where its path comes from.
fn base_dir_fix(origin: crate::base_dir::BaseOrigin) -> &'static str {
    match origin {
        crate::base_dir::BaseOrigin::Default => {
            "remove it (or make it yours with mode 0700), or set KEEPSIGHT_IPC_DIR to a private \
             directory of your own, e.g. `export KEEPSIGHT_IPC_DIR=$(mktemp -d /tmp/ks.XXXXXX)`"
        }
        _ => {
            "point KEEPSIGHT_IPC_DIR at a private directory of your own, e.g. \
             `export KEEPSIGHT_IPC_DIR=$(mktemp -d /tmp/ks.XXXXXX)`"
        }
    }
}

impl IpcError {
    pub(crate) fn port(
        topic: &str,
        operation: &'static str,
        detail: impl core::fmt::Debug,
    ) -> Self {
        IpcError::Port {
            topic: topic.to_owned(),
            operation,
            detail: format!("{detail:?}"),
        }
    }
}

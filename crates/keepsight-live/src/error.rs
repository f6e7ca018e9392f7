//! How a live command fails: bad input (exit 2), or it could not attach or observe (exit 1).

/// A live command's failure.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// Bad arguments: no such run, several live runs, an unknown topic (exit 2).
    #[error("{0}")]
    BadInput(String),
    /// The run belongs to another user (exit 1).
    #[error("{0}")]
    Permission(String),
    /// Anything else while observing (exit 1).
    #[error("{0}")]
    Failed(String),
}

impl LiveError {
    /// The exit code the command line uses for it.
    pub fn exit_code(&self) -> u8 {
        match self {
            LiveError::BadInput(_) => 2,
            LiveError::Permission(_) | LiveError::Failed(_) => 1,
        }
    }
}

impl From<keepsight_ipc::IpcError> for LiveError {
    fn from(e: keepsight_ipc::IpcError) -> Self {
        LiveError::Failed(e.to_string())
    }
}

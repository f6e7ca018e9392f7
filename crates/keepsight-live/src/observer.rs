//! A read-only participant of a live run: it can open subscribers and nothing else.
//!
//! [`Observer`] keeps its iceoryx2 node private and offers no publisher, so an observer
//! cannot publish on any run topic by construction:
//!
//! ```compile_fail
//! fn publish(o: &keepsight_live::Observer) {
//!     let _ = o.publisher(keepsight_msgs::topics::CONTROL_COMMAND);
//! }
//! ```
//!
//! It joins without the run's token, so it admits every sample. Its subscribers are
//! ordinary iceoryx2 subscribers of topics with safe overflow: a publisher overwrites the
//! oldest sample of a full queue instead of waiting, so a slow or stopped (SIGSTOP)
//! observer never holds up the run; it only loses samples.

use crate::discover::RunEntry;
use crate::error::LiveError;
use crate::runinfo;
use keepsight_ipc::{Credentials, FrameSubscriber, Participant, RunNamespace, Subscriber, Topic};
use std::fmt::Debug;

/// A read-only member of a live run.
pub struct Observer {
    participant: Participant,
    ns: RunNamespace,
    root: std::path::PathBuf,
}

impl Observer {
    /// Joins the live run `run` as node `name` (e.g. `observe-echo`).
    pub fn attach(run: &RunEntry, name: &str) -> Result<Observer, LiveError> {
        let base = run.root.parent().unwrap_or(std::path::Path::new("/"));
        let ns = RunNamespace::with_base(&run.info.run_id, base)?;
        if !run.live || !runinfo::lock_held(&run.root) {
            return Err(LiveError::BadInput(format!(
                "--run: {}: the run is not live",
                run.info.run_id
            )));
        }
        let participant = Participant::join_with(&ns, name, Credentials::default())
            .map_err(|e| LiveError::Failed(format!("joining run {}: {e}", ns.run_id())))?;
        Ok(Observer {
            participant,
            ns,
            root: run.root.clone(),
        })
    }

    /// A subscriber of `topic`.
    pub fn subscriber<T: Debug + iceoryx2::prelude::ZeroCopySend + Copy + 'static>(
        &self,
        topic: Topic<T>,
    ) -> Result<Subscriber<T>, LiveError> {
        self.participant
            .subscriber(topic)
            .map_err(|e| LiveError::Failed(format!("{}: {e}", topic.name())))
    }

    /// A subscriber of camera frames.
    pub fn frame_subscriber(&self, topic: Topic<[u8]>) -> Result<FrameSubscriber, LiveError> {
        self.participant
            .frame_subscriber(topic)
            .map_err(|e| LiveError::Failed(format!("{}: {e}", topic.name())))
    }

    /// The run's namespace.
    pub fn namespace(&self) -> &RunNamespace {
        &self.ns
    }

    /// Whether the run is still live (its supervisor holds the lock).
    pub fn run_live(&self) -> bool {
        runinfo::lock_held(&self.root)
    }

    /// The run's current run-info (services' pids, states and restarts).
    pub fn info(&self) -> Option<runinfo::RunInfo> {
        runinfo::RunInfo::read(&self.root).ok()
    }
}

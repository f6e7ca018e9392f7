//! The only place keepsight talks to iceoryx2 directly.
//!
//! - [`RunNamespace`]: a run id's own iceoryx2 prefix and root path, contract check, cleanup
//!   of dead nodes, removal of everything the run created;
//! - [`Participant`]: one process's node, handing out typed [`Publisher`]/[`Subscriber`]
//!   pairs (each with a notifier / listener on an event service of the same name) and
//!   zero-copy [`FramePublisher`]/[`FrameSubscriber`] for `camera/frame`;
//! - [`run_wait_loop`]: block on several inputs with per-input deadlines and a tick,
//!   returning on SIGINT/SIGTERM/SIGHUP and resuming after any other signal;
//! - [`signals`]: which signals mean stop (and Ctrl-Z), latched per process;
//! - [`heartbeat`]: the liveness beat every wait loop writes for the supervisor;
//! - [`Credentials`]: the run token and incarnation stamped into every sample's
//!   [`keepsight_msgs::SampleOrigin`] header; subscribers drop samples without the run's token;
//! - [`Topic`]: ports are opened from the typed topic table of [`keepsight_msgs::topics`],
//!   which carries each topic's sizing and publisher policy.

mod base_dir;
mod clock;
mod contract;
mod error;
pub mod heartbeat;
mod namespace;
mod origin;
mod ports;
mod qos;
pub mod signals;
mod stale;
pub mod wait;

pub use base_dir::{BaseOrigin, DEFAULT_IPC_BASE_PREFIX, IPC_BASE_ENV, default_ipc_base, ipc_base};
pub use clock::monotonic_ns;
pub use contract::Contract;
pub use error::IpcError;
pub use namespace::{
    CleanupReport, NodeInfo, RUN_ID_ENV, RunNamespace, SELF_MANAGED_FILE, SHM_DIR,
};
pub use origin::{Credentials, INCARNATION_ENV, RUN_TOKEN_ENV, RunToken, admits};
pub use ports::{
    DATA_EVENT, Frame, FrameLoan, FramePublisher, FrameSubscriber, Ipc, PUBLISHER_DEAD_EVENT,
    Participant, Publisher, REHEARSAL_EVENT, Subscriber, TopicListener, Wakeable, mirror_config,
};
pub use qos::{PublisherPolicy, Topic, TopicQos};
pub use stale::{MARKER_FILE, ORPHAN_MIN_AGE};
pub use wait::{LoopExit, WaitInput, Wake, run_wait_loop, try_run_wait_loop};

/// Routes iceoryx2's own log records (target `iceoryx2_bb_loggers`) at `level` and above into
/// `tracing`; call once at process start, after installing the tracing subscriber.
pub fn init_iceoryx2_logging() {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Warn);
}

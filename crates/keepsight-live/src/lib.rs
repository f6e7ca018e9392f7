//! Live introspection of a running keepsight run (`keepsight ls`, `echo`, `hz`, `top`,
//! `stop`, and `run --live`).
//!
//! - [`runinfo`]: the run-info file a supervisor keeps in its run's root directory, and the
//!   lock that proves the run is live;
//! - [`discover`]: finding runs and the one to attach to;
//! - [`Observer`]: a read-only member of a run (subscribers only);
//! - [`tap`], [`decode`], [`rate`], [`stream`]: a topic's messages as JSON or text lines,
//!   and its rate;
//! - [`top`]: the `top` model, its terminal view and `--once --json`;
//! - [`stop`]: a graceful stop through the supervisor's Ctrl-C path;
//! - [`cli`]: the commands' arguments and dispatch.

pub mod cli;
pub mod decode;
pub mod discover;
mod error;
pub mod foxglove_live;
pub mod hooks;
pub mod ls;
mod observer;
pub mod procstat;
pub mod rate;
pub mod remote;
pub mod runinfo;
pub mod stop;
pub mod stream;
pub mod tap;
pub mod top;

pub use error::LiveError;
pub use hooks::RunHooks;
pub use observer::Observer;
pub use runinfo::{RemoteRun, RunInfo, RunInfoWriter, ServiceInfo};

//! What a supervisor does for its observers, in one value: the run-info file and its lock
//! ([`crate::runinfo`]), and the `--live` Foxglove server ([`crate::foxglove_live`]).

use crate::error::LiveError;
use crate::foxglove_live::LiveServer;
use crate::runinfo::{RunInfo, RunInfoWriter, ServiceInfo};
use keepsight_ipc::{Credentials, RunNamespace};
use std::net::SocketAddr;
use std::path::Path;

/// A run's side of live introspection, held by its supervisor for the run's life.
pub struct RunHooks {
    info: Option<RunInfoWriter>,
    _live: Option<LiveServer>,
}

impl RunHooks {
    /// Starts the `--live` server (when `live` is given) and writes the run-info file (a
    /// file that cannot be written is logged: the run goes on without `ls`).
    pub fn start(
        ns: &RunNamespace,
        config: &keepsight_config::Config,
        (config_file, out_dir): (&Path, &Path),
        live: Option<SocketAddr>,
        credentials: Credentials,
    ) -> Result<RunHooks, LiveError> {
        let server = live
            .map(|addr| LiveServer::start(addr, ns, credentials, config))
            .transpose()?;
        let mut info = RunInfo::new(ns.run_id(), config, config_file, out_dir);
        info.live_addr = server.as_ref().map(|s| s.addr().to_string());
        let writer = RunInfoWriter::start(ns.root(), info)
            .inspect_err(|e| {
                tracing::warn!(error = %e, "no run-info file: `keepsight ls` will not list this run")
            })
            .ok();
        Ok(RunHooks {
            info: writer,
            _live: server,
        })
    }

    /// The services' current pids, states and restarts.
    pub fn update(&mut self, services: Vec<ServiceInfo>) {
        if let Some(w) = &mut self.info {
            w.update(services);
        }
    }
}

//! What a supervisor does for its observers, in one value: the run-info file and its lock
//! ([`crate::runinfo`]), and the `--live` Foxglove server ([`crate::foxglove_live`]).

use crate::error::LiveError;
use crate::foxglove_live::LiveServer;
use crate::procstat::{MemoryMeter, ServiceMemory};
use crate::runinfo::{RunInfo, RunInfoWriter, ServiceInfo};
use keepsight_ipc::{Credentials, RunNamespace};
use std::net::SocketAddr;
use std::path::Path;

/// A run's side of live introspection, held by its supervisor for the run's life.
pub struct RunHooks {
    info: Option<RunInfoWriter>,
    live: Option<LiveServer>,
    memory: MemoryMeter,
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
            live: server,
            memory: MemoryMeter::default(),
        })
    }

    /// The services' current pids, states and restarts; also samples their memory and the
    /// supervisor's (see [`RunHooks::memory`]).
    pub fn update(&mut self, services: Vec<ServiceInfo>) {
        self.sample_memory(&services, false);
        if let Some(w) = &mut self.info {
            w.update(services);
        }
    }

    /// Samples the memory of `services` and of this process (`supervisor`) now, or when
    /// due (`force` false).
    pub fn sample_memory(&mut self, services: &[ServiceInfo], force: bool) {
        let procs = services
            .iter()
            .filter_map(|s| Some((s.name.as_str(), s.pid?)));
        let me = std::iter::once(("supervisor", std::process::id()));
        self.memory.sample(procs.chain(me), force);
    }

    /// Stops the `--live` server (its clients hear that the run ended) and returns what it
    /// counted (`summary.json`'s `live`); `None` without `--live`.
    pub fn stop_live(&mut self) -> Option<crate::foxglove_live::LiveReport> {
        self.live.take().map(LiveServer::stop)
    }

    /// Resident memory per process over the run (`summary.json`'s `memory`).
    pub fn memory(&self) -> std::collections::BTreeMap<String, ServiceMemory> {
        self.memory.report()
    }
}

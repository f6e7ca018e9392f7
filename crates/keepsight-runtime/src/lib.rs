//! What every keepsight service process shares: the common command line, loading and
//! validating the config (bad input: one line, exit code 2), logging through `tracing`
//! (iceoryx2's own records included), joining the run namespace, and signalling readiness
//! to the supervisor.
//!
//! A service's `main.rs` is wiring only:
//!
//! ```no_run
//! fn main() -> std::process::ExitCode {
//!     keepsight_runtime::service_main("keepsight-plant-sim", "plant", "Simulated plant", |ctx| {
//!         // open ports through ctx.participant, then:
//!         ctx.mark_ready();
//!         Ok(())
//!     })
//! }
//! ```

mod error_chain;
mod locate;
pub mod network_rejections;
pub mod os_tuning;
pub mod process;
pub mod process_state;
pub mod service_manager;

pub use error_chain::ErrorChain;
use keepsight_config::{Config, ConfigError};
use keepsight_ipc::{Participant, RunNamespace};
pub use locate::{build_command, build_hint, build_hint_for, locate_binary};
use std::path::PathBuf;
use std::process::ExitCode;

/// Exit code for bad input (config, arguments), as docs/design.md §7 fixes it.
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code for a run-time failure.
pub const EXIT_FAILURE: u8 = 1;

/// Command-line arguments every service takes.
#[derive(Debug, Clone, clap::Args)]
pub struct ServiceArgs {
    /// Scenario config file (TOML).
    pub config: PathBuf,
    /// Override a config key, e.g. `--set controller.law="ideal"` (repeatable).
    #[arg(long = "set", value_name = "KEY=TOML_VALUE")]
    pub overrides: Vec<String>,
    /// Run namespace to join (set by `keepsight run`).
    #[arg(long, env = keepsight_ipc::RUN_ID_ENV)]
    pub run_id: String,
}

/// A started service: its config, namespace and iceoryx2 node.
pub struct ServiceContext {
    /// The service's name (also its iceoryx2 node name).
    pub name: String,
    /// The validated config.
    pub config: Config,
    /// The run namespace.
    pub ns: RunNamespace,
    /// The service's node in the namespace.
    pub participant: Participant,
    /// Page faults (minor, major) when the service became ready.
    faults_at_ready: [std::sync::atomic::AtomicU64; 2],
}

/// Why a service could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The config is invalid (exit code 2).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Joining the run namespace failed (exit code 1).
    #[error(transparent)]
    Ipc(#[from] keepsight_ipc::IpcError),
}

/// Installs the `tracing` subscriber (filter from `RUST_LOG`, default `info`, on stderr) and
/// routes iceoryx2's log records into it.
pub fn init_logging() {
    init_logging_with(None);
}

/// A `tracing` layer that sees every event besides the stderr log (e.g. a recording's
/// event channel).
pub type ExtraLayer =
    Box<dyn tracing_subscriber::Layer<tracing_subscriber::Registry> + Send + Sync>;

/// Like [`init_logging`], with an extra layer.
pub fn init_logging_with(extra: Option<ExtraLayer>) {
    use tracing_subscriber::Layer;
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,iceoryx2_bb_loggers=warn"));
    // `RUST_LOG` filters the stderr log only: the extra layer (a recording's events) sees
    // every INFO event whatever the log level.
    let _ = tracing_subscriber::registry()
        .with(extra.map(|l| l.with_filter(tracing_subscriber::filter::LevelFilter::INFO)))
        .with(
            tracing_subscriber::fmt::layer()
                .with_writer(std::io::stderr)
                // Colour only on a terminal: services log into files (`logs/*.log`), which
                // must stay plain text for grep, journalctl and the recording's log channel.
                .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
                .with_target(false)
                .with_filter(filter),
        )
        .try_init();
    keepsight_ipc::init_iceoryx2_logging();
}

/// Loads the config and joins the namespace as node `name`.
pub fn try_start(name: &str, args: &ServiceArgs) -> Result<ServiceContext, StartError> {
    let config = keepsight_config::load(&args.config, &args.overrides)?;
    let ns = RunNamespace::new(&args.run_id)?;
    let participant = Participant::join(&ns, name)?;
    Ok(ServiceContext {
        name: name.to_owned(),
        config,
        ns,
        participant,
        faults_at_ready: Default::default(),
    })
}

/// Like [`try_start`] for node `name`, but on failure prints one line naming the problem
/// (prefixed with `binary`) and exits (code 2 for bad input, 1 otherwise). Also initializes
/// logging.
pub fn start(binary: &str, name: &str, args: &ServiceArgs) -> ServiceContext {
    init_logging();
    match try_start(name, args) {
        Ok(ctx) => ctx,
        Err(e) => {
            eprintln!("{binary}: {e}");
            // Bad config is bad input; failing to join the namespace is a run-time failure.
            let code = match e {
                StartError::Config(_) => EXIT_BAD_INPUT,
                StartError::Ipc(_) => EXIT_FAILURE,
            };
            std::process::exit(code.into());
        }
    }
}

/// Directory in the namespace root where services drop their ready markers.
pub fn ready_dir(ns: &RunNamespace) -> PathBuf {
    ns.root().join("ready")
}

/// Path of `service`'s heartbeat file in `ns` (see [`keepsight_ipc::heartbeat`]).
pub fn heartbeat_file(ns: &RunNamespace, service: &str) -> PathBuf {
    ns.root().join("heartbeat").join(service)
}

/// Path of `service`'s ready marker in `ns`.
pub fn ready_file(ns: &RunNamespace, service: &str) -> PathBuf {
    ready_dir(ns).join(service)
}

impl ServiceContext {
    /// Tells the supervisor that every port is open and the service is processing: writes
    /// the ready marker (containing the pid) atomically.
    pub fn mark_ready(&self) {
        let dir = ready_dir(&self.ns);
        let file = ready_file(&self.ns, &self.name);
        let tmp = dir.join(format!(".{}.{}", self.name, std::process::id()));
        // Beat before the marker appears, so the supervisor never reads a predecessor's beat.
        if let Err(e) = keepsight_ipc::heartbeat::start(&heartbeat_file(&self.ns, &self.name)) {
            tracing::warn!(service = %self.name, error = %e, "cannot write heartbeat");
        }
        let ok = std::fs::create_dir_all(&dir)
            .and_then(|_| std::fs::write(&tmp, std::process::id().to_string()))
            .and_then(|_| std::fs::rename(&tmp, &file));
        if let Err(e) = ok {
            tracing::warn!(service = %self.name, error = %e, "cannot write ready marker");
        }
        let (minor, major) = os_tuning::faults_now();
        self.faults_at_ready[0].store(minor, std::sync::atomic::Ordering::Relaxed);
        self.faults_at_ready[1].store(major, std::sync::atomic::Ordering::Relaxed);
        tracing::info!(service = %self.name, run_id = self.ns.run_id(), "ready");
    }
}

/// How a service's run ended badly.
#[derive(Debug)]
pub enum Failure {
    /// Its input is unusable (config, device path, goal-features file): exit code 2.
    BadInput(String),
    /// It failed while running: exit code 1.
    Failed(String),
}

impl Failure {
    /// A run-time failure.
    pub fn failed(e: impl std::fmt::Display) -> Self {
        Failure::Failed(e.to_string())
    }

    /// A bad-input failure.
    pub fn bad_input(e: impl std::fmt::Display) -> Self {
        Failure::BadInput(e.to_string())
    }
}

impl From<keepsight_ipc::IpcError> for Failure {
    fn from(e: keepsight_ipc::IpcError) -> Self {
        Failure::failed(e)
    }
}

/// The command line every service has: the common [`ServiceArgs`].
#[derive(Debug, clap::Parser)]
struct ServiceCli {
    #[command(flatten)]
    service: ServiceArgs,
}

/// The config a service's command line names, if it parses and loads (`None` otherwise:
/// [`service_main`] then reports the problem). For a `main` that must choose its binary
/// before it starts (see [`exec_sibling`]).
pub fn peek_config() -> Option<Config> {
    use clap::Parser;
    let cli = ServiceCli::try_parse().ok()?;
    keepsight_config::load(&cli.service.config, &cli.service.overrides).ok()
}

/// Replaces this process with its sibling `binary` (found by [`locate_binary`]), same
/// arguments and environment, same pid (so the supervisor's view of the service does not
/// change); returns only when that fails. Call it before joining the run's namespace.
pub fn exec_sibling(binary: &str) -> std::io::Error {
    use std::os::unix::process::CommandExt;
    let Some(program) = locate_binary(binary) else {
        return std::io::Error::new(
            std::io::ErrorKind::NotFound,
            format!(
                "no executable `{binary}` next to this one or on PATH; {}",
                build_hint()
            ),
        );
    };
    std::process::Command::new(program)
        .args(std::env::args_os().skip(1))
        .exec()
}

/// The whole `main` of a service: parses [`ServiceArgs`] (help names `binary` and
/// `about`), loads the config, joins the namespace as node `node_name`, runs `run` and turns
/// its outcome into one line on stderr and the exit code (0, 1, or 2 for bad input).
pub fn service_main(
    binary: &'static str,
    node_name: &str,
    about: &'static str,
    run: impl FnOnce(&ServiceContext) -> Result<(), Failure>,
) -> ExitCode {
    use clap::{CommandFactory, FromArgMatches};
    let matches = ServiceCli::command()
        .name(binary)
        .about(about)
        .get_matches();
    let cli = ServiceCli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    // Before start-up work: a stop signal while starting must not kill the process outright.
    keepsight_ipc::signals::install();
    let ctx = start(binary, node_name, &cli.service);
    let memory_locked = os_tuning::apply(&ctx.config, node_name);
    let outcome = run(&ctx);
    let at_ready = ctx
        .faults_at_ready
        .each_ref()
        .map(|a| a.load(std::sync::atomic::Ordering::Relaxed));
    os_tuning::write_faults(
        &ctx.ns,
        node_name,
        (at_ready[0], at_ready[1]),
        memory_locked,
    );
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::BadInput(line)) => {
            eprintln!("{binary}: {line}");
            ExitCode::from(EXIT_BAD_INPUT)
        }
        Err(Failure::Failed(line)) => {
            eprintln!("{binary}: {line}");
            ExitCode::from(EXIT_FAILURE)
        }
    }
}

//! The link as a service of a run (`[link] enabled = true`): the run's linked topics to and
//! from the other hosts (each one way: out what this host publishes, in, from the pipeline
//! role only, what the other host of a split pipeline publishes), the run's info to ground
//! stations, and, with a credential, remote stop.

use crate::carrier::LinkPolicy;
use crate::control;
use crate::pump::Pump;
use crate::session_config::{Access, Credential, SessionPlan, dictionary_text};
use crate::traffic::rate_lines;
use keepsight_config::{Config, LinkDirection};
use keepsight_ipc::RunNamespace;
use keepsight_runtime::network_rejections::{NetworkRejections, write_rejections};
use keepsight_runtime::{Failure, ServiceContext};
use std::io::Write;
use std::ops::ControlFlow;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// How often the link logs what crossed it.
const REPORT_EVERY: Duration = Duration::from_secs(10);
/// How often the link rewrites its rejection counts while they grow.
const REJECTIONS_EVERY: Duration = Duration::from_millis(500);

/// A credential `[link]` names, read and checked (bad input when unusable).
pub fn credential(key: &str, file: Option<&Path>) -> Result<Option<Credential>, Failure> {
    file.map(|f| Credential::read(f).map_err(|e| Failure::bad_input(format!("{key}: {e}"))))
        .transpose()
}

/// Opens the Zenoh session of `plan`.
pub fn open_session(plan: &SessionPlan) -> Result<zenoh::Session, Failure> {
    let config = plan.to_zenoh().map_err(Failure::bad_input)?;
    zenoh::open(config).wait().map_err(|e| {
        Failure::failed(format!(
            "opening the Zenoh session (listen {:?}, connect {:?}): {e}",
            plan.listen, plan.connect
        ))
    })
}

/// Stops the run as Ctrl-C does: SIGINT to the supervisor that started this service.
fn stop_supervisor() -> Result<String, String> {
    // SAFETY: getppid has no preconditions.
    let parent = unsafe { libc::getppid() } as u32;
    keepsight_live::stop::interrupt_supervisor(parent).map_err(|e| e.to_string())?;
    Ok(format!(
        "stopping: the supervisor (pid {parent}) commands the robot to zero and writes the outputs"
    ))
}

/// Writes Zenoh's dictionary of the accepted credentials into the run's private root
/// (mode 0600 in a 0700 directory; removed with the namespace).
fn write_dictionary(ns: &RunNamespace, accepted: &[&Credential]) -> Result<PathBuf, Failure> {
    let path = ns.root().join("link-dictionary");
    let _ = std::fs::remove_file(&path);
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&path)
        .and_then(|mut f| f.write_all(dictionary_text(accepted).as_bytes()))
        .map_err(|e| Failure::failed(format!("{}: {e}", path.display())))?;
    Ok(path)
}

/// The session of a run member: its credentials, its dictionary and the roles' access.
fn member_plan(config: &Config, ns: &RunNamespace) -> Result<SessionPlan, Failure> {
    let link = &config.link;
    let pipeline = credential("link.credential_file", link.credential_file.as_deref())?;
    let ground = credential(
        "link.ground_credential_file",
        link.ground_credential_file.as_deref(),
    )?;
    let accepted: Vec<&Credential> = pipeline.iter().chain(ground.iter()).collect();
    let dictionary = (!accepted.is_empty())
        .then(|| write_dictionary(ns, &accepted))
        .transpose()?;
    let access = Access {
        authenticated: !accepted.is_empty(),
        ground_user: ground.as_ref().map(|g| g.user().to_owned()),
        ground_may_stop: link.ground_may_stop,
        imports: link.imports(&config.supervisor),
    };
    Ok(SessionPlan {
        mode: link.mode,
        listen: link.listen.clone(),
        connect: link.connect.clone(),
        credential: pipeline.or(ground),
        dictionary,
        access: Some(access),
    })
}

/// Which way each linked topic crosses this host (its event service alike).
fn member_policy(ctx: &ServiceContext) -> LinkPolicy {
    let config = &ctx.config;
    let directions = config
        .link
        .topics
        .iter()
        .filter_map(|t| Some((t.clone(), config.link.direction(t, &config.supervisor)?)))
        .collect();
    let token = ctx.participant.credentials().token;
    LinkPolicy {
        directions,
        token: (!token.is_none()).then(|| token.words()),
    }
}

/// Writes the rejection counts when they changed (warns once when it cannot).
struct RejectionReport<'a> {
    ns: &'a RunNamespace,
    written: NetworkRejections,
    last: Instant,
    failed: bool,
}

impl RejectionReport<'_> {
    fn update(&mut self, now: &NetworkRejections, force: bool) {
        if *now == self.written || (!force && self.last.elapsed() < REJECTIONS_EVERY) {
            return;
        }
        self.last = Instant::now();
        match write_rejections(self.ns, now) {
            Ok(()) => self.written = now.clone(),
            Err(e) if !self.failed => {
                self.failed = true;
                tracing::warn!(error = %e, "cannot write the link's rejection counts");
            }
            Err(_) => {}
        }
    }
}

/// The service's body.
pub fn run(ctx: &ServiceContext) -> Result<(), Failure> {
    let link = &ctx.config.link;
    let plan = member_plan(&ctx.config, &ctx.ns)?;
    let authenticated = plan.dictionary.is_some();
    let session = open_session(&plan)?;
    let policy = member_policy(ctx);
    let imports: Vec<&String> = policy
        .directions
        .iter()
        .filter(|(_, d)| **d == LinkDirection::Import)
        .map(|(t, _)| t)
        .collect();
    tracing::info!(
        listen = ?plan.listen,
        connect = ?plan.connect,
        topics = ?link.topics,
        imports = ?imports,
        authenticated,
        ground_role = link.ground_credential_file.is_some(),
        remote_stop = authenticated,
        "link up"
    );
    let mut pump =
        Pump::new(&ctx.participant, &ctx.ns, &session, policy.clone()).map_err(Failure::failed)?;
    let stop: Option<Box<dyn Fn() -> Result<String, String> + Send + Sync>> =
        authenticated.then(|| Box::new(stop_supervisor) as _);
    let _control = control::serve(
        &session,
        ctx.ns.run_id(),
        ctx.ns.root().join("run-info.json"),
        stop,
    )
    .map_err(|e| Failure::failed(format!("serving the run's control plane: {e}")))?;
    ctx.mark_ready();
    let start = Instant::now();
    let mut last_report = start;
    let gate = pump.gate();
    let mut rejections = RejectionReport {
        ns: &ctx.ns,
        written: NetworkRejections::new(),
        last: start,
        failed: false,
    };
    pump.run(|traffic| {
        rejections.update(&gate.rejections(), false);
        if last_report.elapsed() >= REPORT_EVERY {
            last_report = Instant::now();
            let seconds = start.elapsed().as_secs_f64();
            for line in rate_lines(&traffic.snapshot(), seconds) {
                tracing::info!("traffic (mean since start): {line}");
            }
        }
        ControlFlow::Continue(())
    })?;
    rejections.update(&gate.rejections(), true);
    let seconds = start.elapsed().as_secs_f64();
    let totals = pump.traffic().snapshot();
    for line in rate_lines(&totals, seconds) {
        tracing::info!("traffic over {seconds:.1} s: {line}");
    }
    if let Ok(json) = serde_json::to_string(&totals) {
        tracing::info!(seconds, "traffic totals {json}");
    }
    let _ = session.close().wait();
    Ok(())
}

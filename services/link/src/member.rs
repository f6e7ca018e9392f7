//! The link as a service of a run (`[link] enabled = true`): the run's linked topics to and
//! from the other hosts, the run's info to ground stations, and, with a credential, remote
//! stop.

use crate::control;
use crate::pump::Pump;
use crate::session_config::{Credential, SessionPlan};
use crate::traffic::rate_lines;
use keepsight_runtime::{Failure, ServiceContext};
use std::ops::ControlFlow;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// How often the link logs what crossed it.
const REPORT_EVERY: Duration = Duration::from_secs(10);

/// The credential `[link]` names, read and checked (bad input when unusable).
pub fn credential(file: Option<&std::path::Path>) -> Result<Option<Credential>, Failure> {
    file.map(|f| {
        Credential::read(f).map_err(|e| Failure::bad_input(format!("link.credential_file: {e}")))
    })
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

/// The service's body.
pub fn run(ctx: &ServiceContext) -> Result<(), Failure> {
    let link = &ctx.config.link;
    let credential = credential(link.credential_file.as_deref())?;
    let authenticated = credential.is_some();
    let plan = SessionPlan {
        mode: link.mode,
        listen: link.listen.clone(),
        connect: link.connect.clone(),
        credential,
    };
    let session = open_session(&plan)?;
    let mut pump =
        Pump::new(&ctx.participant, &ctx.ns, &session, &link.topics).map_err(Failure::failed)?;
    let stop: Option<Box<dyn Fn() -> Result<String, String> + Send + Sync>> =
        authenticated.then(|| Box::new(stop_supervisor) as _);
    let _control = control::serve(
        &session,
        ctx.ns.run_id(),
        ctx.ns.root().join("run-info.json"),
        stop,
    )
    .map_err(|e| Failure::failed(format!("serving the run's control plane: {e}")))?;
    tracing::info!(
        listen = ?plan.listen,
        connect = ?plan.connect,
        topics = ?link.topics,
        authenticated,
        remote_stop = authenticated,
        "link up"
    );
    ctx.mark_ready();
    let start = Instant::now();
    let mut last_report = start;
    pump.run(|traffic| {
        if last_report.elapsed() >= REPORT_EVERY {
            last_report = Instant::now();
            let seconds = start.elapsed().as_secs_f64();
            for line in rate_lines(&traffic.snapshot(), seconds) {
                tracing::info!("traffic (mean since start): {line}");
            }
        }
        ControlFlow::Continue(())
    })?;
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

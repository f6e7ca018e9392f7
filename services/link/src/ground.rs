//! `keepsight-link ground`: a ground station's end of a link. It joins a remote run over
//! Zenoh and mirrors it into a private namespace on this host (its linked topics, and its
//! run-info with the remote processes' ids left out), so the live tools (`ls`, `echo`, `hz`,
//! `top`) work on it as on a local run, read-only. With `--stop` it asks the run to stop
//! instead (answered only by a run whose link has a credential).

use crate::carrier::LinkPolicy;
use crate::control;
use crate::member::open_session;
use crate::pump::Pump;
use crate::session_config::{Credential, SessionPlan};
use keepsight_config::{LINKABLE_TOPICS, LinkDirection, LinkMode};
use keepsight_ipc::{Credentials, Participant, RunNamespace};
use keepsight_live::{RemoteRun, RunInfo, RunInfoWriter};
use keepsight_runtime::Failure;
use std::io::Write;
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Arguments of `keepsight-link ground`.
#[derive(Debug, clap::Args)]
pub struct GroundArgs {
    /// Zenoh endpoint of the robot's link, e.g. tcp/192.168.1.20:7447 (repeatable).
    #[arg(long, required = true, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// File of one `user:password` line, the credential the robot's link was given.
    #[arg(long, value_name = "FILE")]
    pub credential: Option<PathBuf>,
    /// The run to join, when the robot has several.
    #[arg(long, value_name = "ID")]
    pub run: Option<String>,
    /// Private IPC base directory to mirror the run into (created; removed on exit).
    #[arg(long, value_name = "DIR", required_unless_present = "stop")]
    pub base: Option<PathBuf>,
    /// Ask the run to stop, wait until it has ended, and exit.
    #[arg(long)]
    pub stop: bool,
    /// How long to wait for the robot to answer, seconds.
    #[arg(long, value_name = "S", default_value_t = 10)]
    pub timeout_s: u64,
}

/// How long the remote run may stay silent before the mirror calls it ended.
const SILENT_RUN_ENDED: Duration = Duration::from_secs(3);

fn pick_run(
    runs: Vec<(String, Vec<u8>)>,
    wanted: Option<&str>,
    endpoints: &[String],
) -> Result<(String, RunInfo), Failure> {
    let names: Vec<String> = runs.iter().map(|(id, _)| id.clone()).collect();
    let chosen = match wanted {
        Some(w) => runs.into_iter().find(|(id, _)| id == w).ok_or_else(|| {
            Failure::bad_input(format!(
                "--run: {w}: no such run at {endpoints:?} (runs there: {names:?})"
            ))
        })?,
        None if runs.len() == 1 => runs.into_iter().next().expect("one run"),
        None if runs.is_empty() => {
            return Err(Failure::failed(format!(
                "no keepsight run answered at {endpoints:?} (is its [link] enabled and listening \
                 there? does it need --credential, or another one?)"
            )));
        }
        None => {
            return Err(Failure::bad_input(format!(
                "--run: several runs answer at {endpoints:?} ({names:?}); pick one with --run ID"
            )));
        }
    };
    let info: RunInfo = serde_json::from_slice(&chosen.1).map_err(|e| {
        Failure::failed(format!(
            "run {}: its run-info does not parse: {e}",
            chosen.0
        ))
    })?;
    Ok((chosen.0, info))
}

/// The remote run's info as this host shows it: under the mirror's own id (two namespaces
/// of one id on one machine would share their shared-memory names), with where it really
/// runs, and no process ids (they are another host's).
fn mirrored(mut info: RunInfo, local_id: &str, endpoint: &str) -> RunInfo {
    info.remote = Some(RemoteRun {
        run_id: std::mem::replace(&mut info.run_id, local_id.to_owned()),
        endpoint: endpoint.to_owned(),
    });
    info.supervisor_pid = std::process::id();
    for s in &mut info.services {
        s.pid = None;
    }
    info
}

/// The body of `keepsight-link ground`.
pub fn run(args: &GroundArgs) -> Result<(), Failure> {
    for e in &args.connect {
        keepsight_config::check_endpoint(e)
            .map_err(|r| Failure::bad_input(format!("--connect: {r}")))?;
    }
    let credential = args
        .credential
        .as_deref()
        .map(|f| Credential::read(f).map_err(|e| Failure::bad_input(format!("--credential: {e}"))))
        .transpose()?;
    let plan = SessionPlan {
        mode: LinkMode::Peer,
        listen: Vec::new(),
        connect: args.connect.clone(),
        credential,
        dictionary: None,
        access: None,
    };
    let session = open_session(&plan)?;
    let patience = Duration::from_secs(args.timeout_s);
    let runs = control::wait_for_runs(&session, patience);
    let (run_id, info) = pick_run(runs, args.run.as_deref(), &args.connect)?;
    if args.stop {
        return stop(&session, &run_id, patience);
    }
    let base = args
        .base
        .as_ref()
        .expect("clap requires --base without --stop");
    let local_id = RunNamespace::fresh_run_id(std::process::id()).replacen("run-", "gs-", 1);
    let ns = RunNamespace::with_base(&local_id, base).map_err(Failure::bad_input)?;
    ns.create().map_err(Failure::failed)?;
    let result = mirror(&session, &ns, (&run_id, &args.connect.join(",")), info);
    ns.cleanup_dead_nodes();
    let _ = ns.remove_all();
    let _ = std::fs::remove_dir(base);
    result
}

fn mirror(
    session: &zenoh::Session,
    ns: &RunNamespace,
    (run_id, endpoint): (&str, &str),
    info: RunInfo,
) -> Result<(), Failure> {
    let local_id = ns.run_id().to_owned();
    let mut writer = RunInfoWriter::start(ns.root(), mirrored(info, &local_id, endpoint))
        .map_err(|e| Failure::failed(format!("writing the mirrored run-info: {e}")))?;
    let me = Participant::join_with(ns, "link", Credentials::default())?;
    // A ground station takes every linked topic in and sends nothing out.
    let policy = LinkPolicy {
        directions: LINKABLE_TOPICS
            .iter()
            .map(|t| ((*t).to_owned(), LinkDirection::Import))
            .collect(),
        token: None,
    };
    let mut pump = Pump::new(&me, ns, session, policy).map_err(Failure::failed)?;
    // The parent (`keepsight echo --connect ...`) waits for this line.
    println!("ready {local_id}");
    let _ = std::io::stdout().flush();
    let mut last_answer = Instant::now();
    let mut last_ask = Instant::now();
    pump.run(|_| {
        if last_ask.elapsed() >= Duration::from_secs(1) {
            last_ask = Instant::now();
            let answers = control::query_runs(session, Duration::from_millis(500));
            match answers.into_iter().find(|(id, _)| *id == run_id) {
                Some((_, bytes)) => {
                    last_answer = Instant::now();
                    if let Ok(info) = serde_json::from_slice::<RunInfo>(&bytes) {
                        writer.update(mirrored(info, &local_id, endpoint).services);
                    }
                }
                None if last_answer.elapsed() >= SILENT_RUN_ENDED => {
                    eprintln!("keepsight-link: run {run_id} stopped answering: it ended or the link is down");
                    return ControlFlow::Break(());
                }
                None => {}
            }
        }
        ControlFlow::Continue(())
    })?;
    Ok(())
}

fn stop(session: &zenoh::Session, run_id: &str, patience: Duration) -> Result<(), Failure> {
    let Some(answer) = control::request_stop(session, run_id, Duration::from_secs(3)) else {
        return Err(Failure::bad_input(format!(
            "stop: run {run_id} refused a remote stop: a run accepts one only over an \
             authenticated link (link.credential_file on the robot, --credential here, the same \
             user:password)"
        )));
    };
    if let Some(e) = answer.strip_prefix("error: ") {
        return Err(Failure::failed(format!("stop: run {run_id}: {e}")));
    }
    eprintln!("keepsight-link: run {run_id}: {answer}");
    let start = Instant::now();
    while start.elapsed() < patience.max(Duration::from_secs(30)) {
        let still = control::query_runs(session, Duration::from_millis(500))
            .iter()
            .any(|(id, _)| id == run_id);
        if !still {
            println!("stopped run {run_id}");
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    Err(Failure::failed(format!(
        "stop: run {run_id} is still answering after the stop request"
    )))
}

//! `keepsight bench [--out DIR] [--quick]`: the latency benchmark, all parts in one
//! invocation on one machine:
//!
//! - [`transport`]: publisher process → subscriber process, iceoryx2 zero-copy against a
//!   serializing, copying Unix-socket transport, five payload sizes, event wake-up (with
//!   idle CPUs polling under a CPU latency limit of 0, and with them allowed to sleep) and
//!   busy polling, pinned to cores 0 and 1;
//! - [`pipeline`]: the real five-process closed loop in realtime at 30 and 120 fps, and at
//!   30 fps with the CPU latency limit and under SCHED_FIFO (each where permitted), to
//!   separate wake-up and scheduling delay from the work;
//! - [`compute`]: detection + pose, rendering, controller and plant steps per operation.
//!
//! Before each part the machine's other load is sampled ([`sysload`]); the machine is
//! described ([`machine`]). Outputs: `bench.json` ([`model`]), `BENCH.md` ([`markdown`]),
//! `latency.svg` ([`svg`]). Targets are evaluated and reported ([`targets`]), never asserted.
//!
//! The bench is its own crate with two binaries: `keepsight-bench` (the user runs it as
//! `keepsight bench ARGS`, which executes the `keepsight-bench` found next to `keepsight`)
//! and `keepsight-bench-peer` (the subscriber process of a transport case). The pipeline part
//! runs the `keepsight` binary as a subprocess (`keepsight run`), so the bench does not depend
//! on the supervisor crate.

pub mod baseline;
pub mod compute;
pub mod ids;
pub mod loaded;
pub mod machine;
pub mod markdown;
pub mod model;
pub mod observed;
pub mod observer;
pub mod pipeline;
pub mod recorded;
pub mod svg;
pub mod sysload;
pub mod targets;
pub mod transport;
pub mod versus;

use keepsight_tuning::affinity;
use keepsight_tuning::cpu_latency::{self, CpuLatencyLimit};
use machine::Machine;
use model::{BenchFile, CpuLatencyInfo, Pinning, SCHEMA};
use pipeline::Variant;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use transport::{Budget, Case, CaseOutcome, TransportEnv, WakeMode};

/// What `keepsight bench` was asked to do.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Output directory.
    pub out_dir: PathBuf,
    /// Fewer samples and shorter runs (under a minute).
    pub quick: bool,
    /// Scenario config of the pipeline part (default: the paper scenario built in).
    pub config: Option<PathBuf>,
    /// The `keepsight` executable (spawned for the pipeline runs as `keepsight run`).
    pub keepsight_exe: PathBuf,
    /// The `keepsight-bench-peer` executable (the subscriber process of a transport case).
    pub peer_exe: PathBuf,
    /// The command line, for the report.
    pub command: String,
    /// Before each part, wait up to this long for other load to settle.
    pub wait_quiet: Duration,
    /// The parts to run (all three by default).
    pub parts: Parts,
}

/// Which parts of the bench run (`--parts transport,pipeline,compute`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Parts {
    /// Transport cases.
    pub transport: bool,
    /// Pipeline runs.
    pub pipeline: bool,
    /// Compute operations.
    pub compute: bool,
}

impl Default for Parts {
    fn default() -> Self {
        Parts {
            transport: true,
            pipeline: true,
            compute: true,
        }
    }
}

impl Parts {
    /// The parts named in `list` (comma-separated `transport`, `pipeline`, `compute`).
    pub fn parse(list: &str) -> Result<Self, String> {
        let mut p = Parts {
            transport: false,
            pipeline: false,
            compute: false,
        };
        for name in list.split(',').map(str::trim) {
            match name {
                "transport" => p.transport = true,
                "pipeline" => p.pipeline = true,
                "compute" => p.compute = true,
                other => {
                    return Err(format!(
                        "unknown part `{other}` (expected transport, pipeline, compute)"
                    ));
                }
            }
        }
        Ok(p)
    }
}

/// Why the bench failed.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// Bad input (exit 2).
    #[error(transparent)]
    BadInput(#[from] keepsight_config::ConfigError),
    /// An output could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: String,
        /// The error.
        source: std::io::Error,
    },
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] keepsight_report::plot::PlotError),
    /// Outputs were written, but some measurements are missing (see the warnings).
    #[error("incomplete: {}", .0.join("; "))]
    Incomplete(Vec<String>),
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> BenchError + '_ {
    move |source| BenchError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Durations and sample counts of a full or quick bench.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Per transport case.
    pub budget: Budget,
    /// Transport cases, in the order they run.
    pub transport_cases: Vec<Case>,
    /// Pipeline runs.
    pub pipeline: Vec<pipeline::Variant>,
    /// Scenario duration of each pipeline run, s.
    pub pipeline_duration_s: f64,
    /// Frames of the compute part.
    pub compute_frames: u64,
    /// Load sampling window before each part.
    pub load_window: Duration,
}

impl Plan {
    /// The plan for `quick` or the full bench, restricted to `parts`.
    pub fn for_parts(quick: bool, parts: Parts) -> Self {
        let mut plan = Plan::new(quick);
        if !parts.transport {
            plan.transport_cases.clear();
        }
        if !parts.pipeline {
            plan.pipeline.clear();
        }
        if !parts.compute {
            plan.compute_frames = 0;
        }
        plan
    }

    /// The plan for `quick` or the full bench.
    pub fn new(quick: bool) -> Self {
        Plan {
            budget: if quick {
                Budget::quick()
            } else {
                Budget::full()
            },
            transport_cases: Case::all(),
            pipeline: vec![
                recorded::variants()[0],
                recorded::variants()[1],
                Variant::stock(120.0),
                Variant {
                    cpu_latency_limit_us: Some(0),
                    ..Variant::stock(30.0)
                },
                Variant {
                    rt_priority: Some(pipeline::RT_PRIORITY),
                    ..Variant::stock(30.0)
                },
                loaded::variants()[0],
                loaded::variants()[1],
                observed::variants()[1],
            ],
            pipeline_duration_s: if quick { 3.0 } else { 20.0 },
            compute_frames: if quick { 60 } else { 600 },
            load_window: Duration::from_millis(500),
        }
    }
}

/// Runs the bench and writes `bench.json`, `BENCH.md` and `latency.svg` into the output
/// directory; `progress` gets one line per step.
pub fn run(opts: &BenchOptions, progress: &dyn Fn(&str)) -> Result<BenchFile, BenchError> {
    let wall = Instant::now();
    let started_unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let mut plan = Plan::for_parts(opts.quick, opts.parts);
    let rt_skipped = match affinity::fifo_permitted() {
        Ok(()) => None,
        Err(e) => {
            plan.pipeline.retain(|v| v.rt_priority.is_none());
            Some(format!(
                "pipeline under SCHED_FIFO skipped: not permitted here ({e})"
            ))
        }
    };
    let kernel_cpu_latency_us = cpu_latency::effective_us();
    let cpu_poll_skipped = match CpuLatencyLimit::hold(0) {
        Ok(_) => None,
        Err(e) => {
            plan.pipeline.retain(|v| v.cpu_latency_limit_us.is_none());
            plan.transport_cases.retain(|c| c.wake != WakeMode::Event);
            Some(format!(
                "CPU latency limit not permitted here ({}; needs root): event cases measured only with idle CPUs allowed to sleep (event-cpu-sleep), pipeline with the limit skipped",
                keepsight_runtime::ErrorChain(&e)
            ))
        }
    };
    let cpu_latency = CpuLatencyInfo {
        limit_us: cpu_poll_skipped.is_none().then_some(0),
        kernel_default_us: kernel_cpu_latency_us,
    };
    let out = &opts.out_dir;
    std::fs::create_dir_all(out).map_err(io_err(out))?;
    let config_path = match &opts.config {
        Some(p) => p.clone(),
        None => pipeline::write_paper_config(&out.join("pipeline")).map_err(io_err(out))?,
    };
    let config = keepsight_config::load(&config_path, &[])?;
    let image = format!("{}x{}", config.camera.width_px, config.camera.height_px);
    let machine = Machine::detect();
    progress(&format!("machine: {}", machine.one_line()));
    // Short paths: iceoryx2's event sockets live under the namespace root, and Unix socket
    // paths are limited to 107 bytes.
    let base = PathBuf::from(format!("/tmp/ksb{}", std::process::id()));
    let transport_base = PathBuf::from(format!("/tmp/ksb{}t", std::process::id()));

    let mut bench = BenchFile {
        schema: SCHEMA.into(),
        quick: opts.quick,
        started_unix_s,
        duration_s: 0.0,
        machine,
        load: Vec::new(),
        pinning: Pinning::default(),
        cpu_latency,
        measurements: Vec::new(),
        targets: Vec::new(),
        comparisons: Vec::new(),
        warnings: rt_skipped.into_iter().chain(cpu_poll_skipped).collect(),
    };
    let sample_load = |bench: &mut BenchFile, part: &str| {
        progress(&format!(
            "checking the machine's load before the {part} part ..."
        ));
        let waited = Instant::now();
        let mut s = sysload::sample(part, plan.load_window, bench.machine.logical_cpus);
        while s.warning.is_some() && waited.elapsed() < opts.wait_quiet {
            progress(&format!(
                "other load keeps {:.2} CPUs busy; waiting for it to settle ({:.0} of {:.0} s) ...",
                s.busy_cpus,
                waited.elapsed().as_secs_f64(),
                opts.wait_quiet.as_secs_f64()
            ));
            std::thread::sleep(Duration::from_secs(2));
            s = sysload::sample(part, plan.load_window, bench.machine.logical_cpus);
        }
        s.waited_s = waited.elapsed().as_secs_f64() - s.window_s;
        if let Some(w) = &s.warning {
            warn(bench, progress, w.clone());
        }
        bench.load.push(s);
    };

    if !plan.transport_cases.is_empty() {
        sample_load(&mut bench, "transport");
    }
    let env = TransportEnv {
        peer_exe: opts.peer_exe.clone(),
        base: transport_base.clone(),
        subscriber_core: None,
        budget: plan.budget,
    };
    std::fs::create_dir_all(&env.base).map_err(io_err(&env.base))?;
    let outcomes = run_transport(&mut bench, env, &plan.transport_cases, progress);
    bench
        .measurements
        .extend(transport::results::measurements(&outcomes));

    if !plan.pipeline.is_empty() {
        sample_load(&mut bench, "pipeline");
    }
    for &variant in &plan.pipeline {
        let label = variant.label();
        let req = pipeline::PipelineRequest {
            exe: opts.keepsight_exe.clone(),
            config: config_path.clone(),
            variant,
            duration_s: plan.pipeline_duration_s,
            out_dir: out.join("pipeline").join(&label),
            ipc_base: base.clone(),
        };
        progress(&format!(
            "pipeline {label}: `keepsight run` in realtime for {} s, scheduling {} ...",
            plan.pipeline_duration_s,
            variant.scheduling()
        ));
        match pipeline::run(&req, &image, progress) {
            Ok(o) => {
                progress(&format!(
                    "pipeline {label}: {} frames, {} without pose; stop: {}",
                    o.frames.captured,
                    o.frames.captured.saturating_sub(o.frames.with_pose),
                    o.summary.stop_reason
                ));
                bench.measurements.extend(pipeline::measurements(&o));
            }
            Err(e) => warn(&mut bench, progress, e.to_string()),
        }
    }
    let ratios = [
        ("30fps-record", recorded::ratio(&bench.measurements)),
        ("30fps-loaded", loaded::ratio(&bench.measurements)),
        ("30fps-observed", observed::ratio(&bench.measurements)),
    ];
    for (case, r) in ratios {
        let Some(r) = r else { continue };
        progress(&format!(
            "pipeline {case}: capture-to-command p99 {}: ratio {:.2}",
            r.params.scheduling.as_deref().unwrap_or(""),
            r.value.unwrap_or(f64::NAN)
        ));
        bench.measurements.push(r);
    }

    if plan.compute_frames > 0 {
        sample_load(&mut bench, "compute");
        progress(&format!(
            "compute: {} frames in process ...",
            plan.compute_frames
        ));
        match compute::measure(&config, plan.compute_frames) {
            Ok(t) => bench.measurements.extend(compute::measurements(&t, &image)),
            Err(e) => warn(
                &mut bench,
                progress,
                format!("compute: {}", keepsight_runtime::ErrorChain(&e)),
            ),
        }
    }
    let _ = std::fs::remove_dir_all(&base);
    let _ = std::fs::remove_dir_all(&transport_base);

    bench.targets = targets::evaluate(&bench);
    bench.comparisons = targets::compare_with_iceoryx2(&bench);
    bench.duration_s = wall.elapsed().as_secs_f64();
    let missing = missing_measurements(&bench, &plan);
    for id in &missing {
        warn(&mut bench, progress, format!("missing measurement {id}"));
    }
    write_outputs(out, &bench, &opts.command)?;
    if missing.is_empty() {
        Ok(bench)
    } else {
        Err(BenchError::Incomplete(missing))
    }
}

/// Pins this thread to core 0 and the subscribers to core 1 (when there are two cores),
/// runs every case (holding the CPU latency limit 0 where the case asks for it) and
/// restores the thread's CPU mask.
fn run_transport(
    bench: &mut BenchFile,
    mut env: TransportEnv,
    cases: &[Case],
    progress: &dyn Fn(&str),
) -> Vec<CaseOutcome> {
    let saved = affinity::current();
    let mut pinning = Pinning::default();
    if bench.machine.logical_cpus >= 2 {
        pinning.publisher_core = Some(0);
        pinning.subscriber_core = Some(1);
        env.subscriber_core = Some(1);
        match affinity::pin_to(0) {
            Ok(()) => pinning.publisher_pinned = true,
            Err(e) => pinning.note = format!("publisher pinning failed: {e}"),
        }
    } else {
        pinning.note = "one logical CPU: both processes share it, not pinned".into();
    }
    let mut outcomes = Vec::new();
    let mut subscribers_pinned = true;
    for (i, case) in cases.iter().enumerate() {
        progress(&format!(
            "transport [{}/{}] {} ...",
            i + 1,
            cases.len(),
            case.label()
        ));
        let _limit = case
            .wake
            .holds_cpu_latency_limit()
            .then(|| CpuLatencyLimit::hold(0).ok())
            .flatten();
        match transport::run_case(&env, *case, i) {
            Ok(o) => {
                subscribers_pinned &= o.peer.pinned_core.is_some();
                if let Some(e) = &o.peer.pin_error {
                    pinning.note = format!("subscriber pinning failed: {e}");
                }
                if o.peer.corrupt > 0 || o.resends > 0 {
                    let w = format!(
                        "{}: {} corrupt messages, {} resends",
                        case.label(),
                        o.peer.corrupt,
                        o.resends
                    );
                    warn(bench, progress, w);
                }
                if let Some(s) = o.peer.latency_ns {
                    progress(&format!(
                        "transport [{}/{}] {}: p50 {} µs, p99 {} µs, {} samples",
                        i + 1,
                        cases.len(),
                        case.label(),
                        markdown::us(s.p50),
                        markdown::us(s.p99),
                        s.count
                    ));
                }
                outcomes.push(o);
            }
            Err(e) => warn(bench, progress, format!("{}: {e}", case.label())),
        }
    }
    pinning.subscriber_pinned = env.subscriber_core.is_some() && subscribers_pinned;
    if let Some(mask) = saved
        && let Err(e) = affinity::restore(&mask)
    {
        warn(
            bench,
            progress,
            format!("could not restore the CPU mask: {e}"),
        );
    }
    bench.pinning = pinning;
    outcomes
}

/// Records a warning in `bench.json` and shows it.
fn warn(bench: &mut BenchFile, progress: &dyn Fn(&str), warning: String) {
    progress(&format!("WARNING: {warning}"));
    bench.warnings.push(warning);
}

/// Every measurement id a complete run of `plan` has.
pub fn expected_ids(plan: &Plan) -> Vec<String> {
    let mut v = Vec::new();
    for case in &plan.transport_cases {
        v.push(ids::transport_latency(
            case.transport,
            case.wake,
            case.payload_bytes,
        ));
        v.push(ids::transport_rate(
            case.transport,
            case.wake,
            case.payload_bytes,
        ));
    }
    for variant in &plan.pipeline {
        let label = variant.label();
        for hop in ids::HOPS.iter().chain(&ids::CAPTURE_TO_POSE_SPLIT) {
            v.push(ids::pipeline_hop(&label, hop));
        }
        for c in ids::FRAME_COUNTERS {
            v.push(ids::pipeline_scalar(&label, c));
        }
        v.push(ids::pipeline_scalar(&label, "achieved_fps"));
    }
    if loaded::variants().iter().all(|l| plan.pipeline.contains(l)) {
        v.push(loaded::ratio_id());
    }
    if observed::variants()
        .iter()
        .all(|l| plan.pipeline.contains(l))
    {
        v.push(observed::ratio_id());
    }
    if recorded::variants()
        .iter()
        .all(|l| plan.pipeline.contains(l))
    {
        v.push(recorded::ratio_id());
    }
    if plan.compute_frames > 0 {
        v.extend(ids::COMPUTE_OPS.iter().map(|op| ids::compute(op)));
    }
    v
}

/// Expected measurements of `plan` that are absent or incomplete.
pub fn missing_measurements(b: &BenchFile, plan: &Plan) -> Vec<String> {
    expected_ids(plan)
        .into_iter()
        .filter(|id| !b.get(id).is_some_and(|m| m.is_complete()))
        .collect()
}

fn write_outputs(out: &Path, bench: &BenchFile, command: &str) -> Result<(), BenchError> {
    let json = out.join("bench.json");
    let text = serde_json::to_string_pretty(bench).expect("bench model serializes");
    std::fs::write(&json, text + "\n").map_err(io_err(&json))?;
    let md = out.join("BENCH.md");
    std::fs::write(&md, markdown::render(bench, command)).map_err(io_err(&md))?;
    svg::draw(&out.join("latency.svg"), bench)?;
    Ok(())
}

//! `BENCH.md`: the tables of one run, drawn from `bench.json`'s model only.

use crate::ids;
use crate::model::{BenchFile, Part};
use crate::transport::{PAYLOADS, TransportKind, WakeMode};
use keepsight_report::stats::Stats;
use std::fmt::Write as _;

/// Microseconds with a precision that suits the magnitude.
pub fn us(ns: f64) -> String {
    let u = ns / 1e3;
    if !u.is_finite() {
        "–".into()
    } else if u < 10.0 {
        format!("{u:.2}")
    } else if u < 100.0 {
        format!("{u:.1}")
    } else {
        format!("{u:.0}")
    }
}

fn ms(ns: f64) -> String {
    format!("{:.3}", ns / 1e6)
}

fn rate(v: Option<f64>) -> String {
    v.map_or("–".into(), |r| format!("{r:.0}"))
}

fn ratio(v: Option<f64>) -> String {
    v.map_or("–".into(), |r| format!("{r:.1}x"))
}

/// The whole `BENCH.md`; `command` is the command line that produced it.
pub fn render(b: &BenchFile, command: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# keepsight latency benchmark\n");
    let _ = writeln!(
        s,
        "`{command}`{} — {:.0} s. Schema `{}`; every number below is in `bench.json`.\n",
        if b.quick {
            " (quick: few samples, indicative only)"
        } else {
            ""
        },
        b.duration_s,
        b.schema
    );
    machine(&mut s, b);
    transport(&mut s, b);
    pipeline(&mut s, b);
    compute(&mut s, b);
    targets(&mut s, b);
    s
}

fn machine(s: &mut String, b: &BenchFile) {
    let m = &b.machine;
    let _ = writeln!(s, "## Machine\n");
    let _ = writeln!(
        s,
        "- CPU: {} ({} logical CPUs{})",
        m.cpu_model,
        m.logical_cpus,
        if m.virtualized {
            ", virtual machine"
        } else {
            ""
        }
    );
    let _ = writeln!(
        s,
        "- Kernel: {}; clock source: {}; governor: {}",
        m.kernel,
        m.clocksource.as_deref().unwrap_or("unknown"),
        m.governor.as_deref().unwrap_or("none exposed")
    );
    let _ = writeln!(
        s,
        "- Memory: {:.1} GiB; build: {}; rustc on PATH: {}",
        m.memory_bytes as f64 / (1u64 << 30) as f64,
        m.build_profile,
        m.rustc.as_deref().unwrap_or("none")
    );
    let p = &b.pinning;
    let core = |c: Option<usize>, ok: bool| match (c, ok) {
        (Some(c), true) => format!("pinned to core {c}"),
        (Some(c), false) => format!("NOT pinned (core {c} requested)"),
        (None, _) => "not pinned".into(),
    };
    let _ = writeln!(
        s,
        "- Transport pinning: publisher {}, subscriber {}{}",
        core(p.publisher_core, p.publisher_pinned),
        core(p.subscriber_core, p.subscriber_pinned),
        if p.note.is_empty() {
            String::new()
        } else {
            format!(" ({})", p.note)
        }
    );
    let c = &b.cpu_latency;
    let _ = writeln!(
        s,
        "- CPU wake-up latency limit (PM QoS `/dev/cpu_dma_latency`) during the transport's event and busy cases: {}; the kernel's setting otherwise: {}\n",
        c.limit_us
            .map_or("not permitted (no `event` cases)".into(), |us| format!(
                "{us} µs (idle CPUs poll)"
            )),
        c.kernel_default_us
            .map_or("unknown".into(), |us| format!("{us} µs"))
    );
    let _ = writeln!(
        s,
        "Load before each part (the bench sleeping; other engineers' builds show up here):\n"
    );
    let _ = writeln!(
        s,
        "| before | load avg 1 min | busy CPUs | steal | busiest processes | waited for quiet |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for l in &b.load {
        let top: Vec<String> = l
            .top
            .iter()
            .take(3)
            .map(|p| format!("{} {:.2}", p.command, p.cpus))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {:.2} | {:.2} | {:.1} % | {} | {:.0} s |",
            l.part,
            l.loadavg_1m,
            l.busy_cpus,
            l.steal_fraction * 100.0,
            top.join(", "),
            l.waited_s.max(0.0)
        );
    }
    if !b.warnings.is_empty() {
        let _ = writeln!(s, "\nWarnings:\n");
        for w in &b.warnings {
            let _ = writeln!(s, "- {w}");
        }
    }
    let _ = writeln!(s);
}

fn stats_cells(st: Option<&Stats>) -> String {
    st.map_or("– | – | – | – | –".into(), |st| {
        format!(
            "{} | {} | {} | {} | {}",
            us(st.p50),
            us(st.p99),
            us(st.p99_9),
            us(st.max),
            st.count
        )
    })
}

fn transport(s: &mut String, b: &BenchFile) {
    let _ = writeln!(s, "## Transport: publisher process → subscriber process\n");
    let _ = writeln!(
        s,
        "One-way latency in µs (CLOCK_MONOTONIC stamp after the publisher filled the payload → message in hand at the subscriber), one message in flight; msg/s is the send-receive-acknowledge rate.\n"
    );
    for w in WakeMode::ALL {
        let title = match w {
            WakeMode::Event => {
                "Event wake-up (iceoryx2 event + WaitSet / blocking read), idle CPUs polling (CPU latency limit 0)"
            }
            WakeMode::Busy => "Busy polling (subscriber spins)",
            WakeMode::EventCpuSleep => {
                "Event wake-up with idle CPUs allowed to sleep (the kernel's default power management)"
            }
        };
        let _ = writeln!(s, "### {title}\n");
        let _ = writeln!(
            s,
            "| payload | transport | p50 µs | p99 µs | p99.9 µs | max µs | samples | msg/s |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
        for (name, bytes) in PAYLOADS {
            for t in TransportKind::ALL {
                let st = b.stats(&ids::transport_latency(t, w, bytes));
                let r = b.value(&ids::transport_rate(t, w, bytes));
                let _ = writeln!(
                    s,
                    "| {name} | {} | {} | {} |",
                    t.name(),
                    stats_cells(st),
                    rate(r)
                );
            }
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "### Copying / zero-copy\n");
    let _ = writeln!(
        s,
        "| payload | wake-up | p50 ratio | p99 ratio | zero-copy p50 vs its 64 B p50 |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    for (name, bytes) in PAYLOADS {
        for w in WakeMode::ALL {
            let zc = b.stats(&ids::transport_latency(TransportKind::ZeroCopy, w, bytes));
            let so = b.stats(&ids::transport_latency(TransportKind::Socket, w, bytes));
            let base = b.stats(&ids::transport_latency(
                TransportKind::ZeroCopy,
                w,
                PAYLOADS[0].1,
            ));
            let div = |a: Option<f64>, b: Option<f64>| match (a, b) {
                (Some(a), Some(b)) if b > 0.0 => Some(a / b),
                _ => None,
            };
            let _ = writeln!(
                s,
                "| {name} | {} | {} | {} | {} |",
                w.name(),
                ratio(div(so.map(|x| x.p50), zc.map(|x| x.p50))),
                ratio(div(so.map(|x| x.p99), zc.map(|x| x.p99))),
                ratio(div(zc.map(|x| x.p50), base.map(|x| x.p50))),
            );
        }
    }
    let _ = writeln!(s);
}

/// Pipeline variants in the order they ran: (label in ids, label in tables).
fn variants(b: &BenchFile) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = Vec::new();
    for m in b.measurements.iter().filter(|m| m.part == Part::Pipeline) {
        let Some(label) = m.id.split('/').nth(1) else {
            continue;
        };
        if v.iter().all(|(l, _)| l != label) {
            let fps = m.params.fps.map_or(String::new(), |f| format!("{f} fps"));
            let sched = match m.params.scheduling.as_deref() {
                Some(s) => s.strip_prefix("default (SCHED_OTHER)").unwrap_or(s),
                None => "",
            };
            let sched = match sched.trim_start_matches(", ") {
                "" => String::new(),
                rest => format!(", {rest}"),
            };
            v.push((label.to_owned(), format!("{fps}{sched}")));
        }
    }
    v
}

/// Pipeline rows in reading order: hop id and label.
const HOP_ROWS: [(&str, &str); 6] = [
    ("capture_to_pose", "capture → pose"),
    (
        "capture_to_frame_published",
        "… of which capture → frame published (camera)",
    ),
    (
        "frame_published_to_pose",
        "… of which frame → pose (hop, wake-up, estimator)",
    ),
    ("pose_to_command", "pose → command"),
    ("capture_to_command", "**capture → command (end to end)**"),
    ("command_to_applied", "command → applied by the plant"),
];

fn pipeline(s: &mut String, b: &BenchFile) {
    let _ = writeln!(
        s,
        "## Pipeline: the closed loop in realtime (five processes)\n"
    );
    let _ = writeln!(
        s,
        "| run | hop | samples | p50 ms | p99 ms | p99.9 ms | max ms |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    let runs = variants(b);
    for (id_label, f) in &runs {
        for (hop, label) in HOP_ROWS {
            let cells = b.stats(&ids::pipeline_hop(id_label, hop)).map_or(
                "– | – | – | – | –".into(),
                |st| {
                    format!(
                        "{} | {} | {} | {} | {}",
                        st.count,
                        ms(st.p50),
                        ms(st.p99),
                        ms(st.p99_9),
                        ms(st.max)
                    )
                },
            );
            let _ = writeln!(s, "| {f} | {label} | {cells} |");
        }
    }
    let _ = writeln!(
        s,
        "\n| run | frames captured | achieved fps | without pose (dropped) | without command |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    for (id_label, f) in &runs {
        let v = |n: &str| b.value(&ids::pipeline_scalar(id_label, n));
        let n = |x: Option<f64>| x.map_or("–".into(), |x| format!("{x:.0}"));
        let _ = writeln!(
            s,
            "| {f} | {} | {} | {} | {} |",
            n(v("frames_captured")),
            v("achieved_fps").map_or("–".into(), |x| format!("{x:.1}")),
            n(v("frames_without_pose")),
            n(v("frames_without_command"))
        );
    }
    let _ = writeln!(s);
}

fn compute(s: &mut String, b: &BenchFile) {
    let _ = writeln!(s, "## Compute: per operation, one thread\n");
    let _ = writeln!(
        s,
        "| operation | samples | p50 µs | p99 µs | max µs | mean µs |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for op in ids::COMPUTE_OPS {
        let cells = b
            .stats(&ids::compute(op))
            .map_or("– | – | – | – | –".into(), |st| {
                format!(
                    "{} | {} | {} | {} | {}",
                    st.count,
                    us(st.p50),
                    us(st.p99),
                    us(st.max),
                    st.mean.map_or("–".into(), us)
                )
            });
        let _ = writeln!(s, "| {} | {cells} |", op.replace('_', " "));
    }
    if let Some(first) = b.value(&ids::compute("detect_and_pose_first_frame")) {
        let _ = writeln!(
            s,
            "\nThe estimator's first frame took {} µs (cold start, whole image searched).",
            us(first)
        );
    }
    crate::versus::markdown(s, b);
    let _ = writeln!(s);
}

fn targets(s: &mut String, b: &BenchFile) {
    let _ = writeln!(s, "## Targets (this run)\n");
    let _ = writeln!(s, "| target | measured | threshold | met |");
    let _ = writeln!(s, "|---|---|---|---|");
    for t in &b.targets {
        let fmt = |v: f64| {
            if t.unit == "ns" {
                format!("{} ms", ms(v))
            } else {
                format!("{v:.2}")
            }
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} {} | {} |",
            t.description,
            t.measured.map_or("not measured".into(), fmt),
            t.comparison,
            fmt(t.threshold),
            match t.met {
                Some(true) => "yes",
                Some(false) => "NO",
                None => "–",
            }
        );
    }
    let _ = writeln!(
        s,
        "\n## Zero-copy hop (64 B) against iceoryx2's published latency\n"
    );
    let _ = writeln!(s, "| published | published µs | this run p50 µs | ratio |");
    let _ = writeln!(s, "|---|---|---|---|");
    for c in &b.comparisons {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            c.published,
            us(c.published_ns),
            c.measured_ns.map_or("–".into(), us),
            ratio(c.ratio)
        );
    }
    let _ = writeln!(
        s,
        "\nWhy the numbers differ is explained in docs/benchmarks.md."
    );
}

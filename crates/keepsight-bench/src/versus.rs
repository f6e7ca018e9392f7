//! keepsight's estimator against the plain OpenCV pipeline ([`crate::baseline`]) on the same
//! frames: the accuracy measurements, their table in `BENCH.md`, and the targets (speed
//! ratios at p50 and accuracy), evaluated in [`crate::targets`].

use crate::compute::ComputeTimes;
use crate::ids;
use crate::model::{BenchFile, Measurement, Params, Part, Target};
use keepsight_pose_estimator::eval::quantile;
use std::fmt::Write;

/// The compute case id of the OpenCV pipeline.
pub const BASELINE_OP: &str = "opencv-baseline";
/// keepsight's tracked estimate (the compute op the baseline is compared with).
const KEEPSIGHT_OP: &str = "detect_and_pose";

/// Accuracy scalars per pipeline: (name, unit).
const ACCURACY: [(&str, &str); 4] = [
    ("valid_poses", "frames"),
    ("position_error_median_mm", "mm"),
    ("position_error_p95_mm", "mm"),
    ("heading_error_median_deg", "deg"),
];

/// Ids of the accuracy scalars, keepsight's then the baseline's.
pub const ACCURACY_IDS: [&str; 8] = [
    "compute/detect_and_pose/valid_poses",
    "compute/detect_and_pose/position_error_median_mm",
    "compute/detect_and_pose/position_error_p95_mm",
    "compute/detect_and_pose/heading_error_median_deg",
    "compute/opencv-baseline/valid_poses",
    "compute/opencv-baseline/position_error_median_mm",
    "compute/opencv-baseline/position_error_p95_mm",
    "compute/opencv-baseline/heading_error_median_deg",
];

fn accuracy_id(op: &str, name: &str) -> String {
    ids::compute(&format!("{op}/{name}"))
}

/// The accuracy scalars of both pipelines on the compared frames (errors against the true
/// pose each frame was rendered at; only frames where the pipeline gave a pose).
pub fn accuracy_measurements(t: &ComputeTimes, image: &str) -> Vec<Measurement> {
    let mut v = Vec::new();
    for (op, errors, who) in [
        (KEEPSIGHT_OP, &t.keepsight_errors, "keepsight's estimator"),
        (BASELINE_OP, &t.baseline_errors, "the plain OpenCV pipeline"),
    ] {
        if errors.is_empty() {
            continue;
        }
        let position: Vec<f64> = errors.iter().map(|e| e.position_m * 1e3).collect();
        let heading: Vec<f64> = errors.iter().map(|e| e.heading_rad.to_degrees()).collect();
        let values = [
            errors.len() as f64,
            quantile(&position, 0.5),
            quantile(&position, 0.95),
            quantile(&heading, 0.5),
        ];
        for ((name, unit), value) in ACCURACY.into_iter().zip(values) {
            v.push(Measurement::scalar(
                accuracy_id(op, name),
                Part::Compute,
                unit,
                &format!("{who} on the timed frames: {}", name.replace('_', " ")),
                Params {
                    op: Some(op.into()),
                    image: Some(image.to_owned()),
                    ..Params::default()
                },
                value,
            ));
        }
    }
    v
}

fn p50(b: &BenchFile, op: &str) -> Option<f64> {
    b.stats(&ids::compute(op)).map(|s| s.p50)
}

fn ratio(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) if b > 0.0 => Some(a / b),
        _ => None,
    }
}

/// The targets against the baseline: tracked estimate >= 10x and full search >= 2x faster
/// at p50, keepsight's median position error at most the baseline's.
pub fn targets(b: &BenchFile) -> Vec<Target> {
    let base = p50(b, BASELINE_OP);
    let error = |op| b.value(&accuracy_id(op, "position_error_median_mm"));
    vec![
        Target::evaluate(
            "opencv-baseline-speedup-tracked",
            "opencv-baseline p50 / keepsight detect + pose p50 (tracked), same frames: at least 10x".into(),
            ratio(base, p50(b, KEEPSIGHT_OP)),
            "ratio",
            ">=",
            10.0,
        ),
        Target::evaluate(
            "opencv-baseline-speedup-full-search",
            "opencv-baseline p50 / keepsight detect + pose p50 with the whole image searched: at least 2x".into(),
            ratio(base, p50(b, "detect_and_pose_full_search")),
            "ratio",
            ">=",
            2.0,
        ),
        Target::evaluate(
            "opencv-baseline-accuracy",
            "keepsight median position error / opencv-baseline's, same frames: at most 1 (equal or better)".into(),
            ratio(error(KEEPSIGHT_OP), error(BASELINE_OP)),
            "ratio",
            "<=",
            1.0,
        ),
    ]
}

/// The per-operation time targets of the compute part (p50 unless named).
pub fn time_targets(b: &BenchFile) -> Vec<Target> {
    let at = |op: &str, p99: bool| {
        b.stats(&ids::compute(op))
            .map(|s| if p99 { s.p99 } else { s.p50 })
    };
    [
        (
            "compute-detect-and-pose-p50",
            "detect_and_pose",
            false,
            60_000.0,
        ),
        (
            "compute-detect-and-pose-p99",
            "detect_and_pose",
            true,
            150_000.0,
        ),
        (
            "compute-after-idle-p50",
            "detect_and_pose_after_idle",
            false,
            100_000.0,
        ),
        (
            "compute-full-search-p50",
            "detect_and_pose_full_search",
            false,
            400_000.0,
        ),
        ("compute-render-p50", "render_frame", false, 25_000.0),
    ]
    .into_iter()
    .map(|(id, op, p99, limit_ns)| {
        Target::evaluate(
            id,
            format!(
                "compute/{op} {} at 640x480: at most {} µs",
                if p99 { "p99" } else { "p50" },
                limit_ns / 1e3
            ),
            at(op, p99),
            "ns",
            "<=",
            limit_ns,
        )
    })
    .collect()
}

/// The accuracy table of `BENCH.md` (nothing when the comparison did not run).
pub fn markdown(s: &mut String, b: &BenchFile) {
    let row = |op: &str| -> Option<String> {
        let v = |name| b.value(&accuracy_id(op, name));
        Some(format!(
            "{:.0} | {:.2} | {:.2} | {:.3}",
            v("valid_poses")?,
            v("position_error_median_mm")?,
            v("position_error_p95_mm")?,
            v("heading_error_median_deg")?
        ))
    };
    let (Some(ours), Some(theirs)) = (row(KEEPSIGHT_OP), row(BASELINE_OP)) else {
        return;
    };
    let _ = writeln!(
        s,
        "\nAccuracy on the same frames (error against the true pose of each frame; frames where the pipeline gave a pose):\n"
    );
    let _ = writeln!(
        s,
        "| pipeline | frames with a pose | position error median mm | p95 mm | heading error median deg |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    let _ = writeln!(s, "| keepsight (detect and pose) | {ours} |");
    let _ = writeln!(s, "| opencv-baseline | {theirs} |");
}

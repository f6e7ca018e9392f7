//! The `30fps-record` case of the pipeline part: the same 30 fps realtime closed loop as
//! `30fps`, recorded with `keepsight run --record` (every frame, lossless). Its
//! capture-to-command p99 divided by that of `30fps`, both from the same bench run, is what
//! recording costs the loop (target: at most 1.1).

use crate::model::Measurement;
use crate::pipeline::Variant;

/// Recording may make the capture-to-command p99 at most this many times the unrecorded one.
pub const MAX_P99_RATIO: f64 = 1.1;

/// The unrecorded case and the recorded one.
pub fn variants() -> [Variant; 2] {
    let plain = Variant::stock(30.0);
    [
        plain,
        Variant {
            record: true,
            ..plain
        },
    ]
}

/// The ratio measurement `pipeline/30fps-record/capture_to_command_p99_ratio` (recorded p99 /
/// unrecorded p99) from the measurements of both variants, when both ran.
pub fn ratio(measurements: &[Measurement]) -> Option<Measurement> {
    let [plain, recorded] = variants();
    crate::loaded::p99_ratio(
        measurements,
        [&recorded, &plain],
        ratio_id(),
        "capture-to-command p99 at 30 fps with --record divided by without (what recording costs the loop; at most 1.1)",
    )
}

/// Id of the ratio measurement.
pub fn ratio_id() -> String {
    crate::ids::pipeline_scalar(&variants()[1].label(), "capture_to_command_p99_ratio")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Params, Part};
    use keepsight_report::stats::Stats;

    fn p99_of(label: &str, p99_ms: f64) -> Measurement {
        Measurement::distribution(
            crate::ids::pipeline_hop(label, "capture_to_command"),
            Part::Pipeline,
            "ns",
            "d",
            Params::default(),
            Stats {
                count: 100,
                min: None,
                p50: p99_ms * 0.5e6,
                p90: None,
                p99: p99_ms * 1e6,
                p99_9: p99_ms * 1e6,
                max: p99_ms * 1e6,
                mean: None,
            },
        )
    }

    #[test]
    fn labels_and_ratio() {
        let [p, r] = variants();
        assert_eq!(
            (p.label(), r.label()),
            ("30fps".into(), "30fps-record".into())
        );
        assert!(r.scheduling().contains("recorded"), "{}", r.scheduling());
        assert!(ratio(&[p99_of("30fps", 2.0)]).is_none());
        let m = ratio(&[p99_of("30fps", 2.0), p99_of("30fps-record", 2.2)]).unwrap();
        assert_eq!(m.id, "pipeline/30fps-record/capture_to_command_p99_ratio");
        assert!((m.value.unwrap() - 1.1).abs() < 1e-12);
    }
}

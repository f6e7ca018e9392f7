//! Measurement ids of `bench.json` (documented in `docs/benchmarks.md`).

use crate::transport::{TransportKind, WakeMode};

/// Pipeline hops, as in `summary.json`'s `latency`.
pub const HOPS: [&str; 4] = [
    "capture_to_pose",
    "pose_to_command",
    "capture_to_command",
    "command_to_applied",
];

/// capture → pose split by the observer at the frame's publish stamp.
pub const CAPTURE_TO_POSE_SPLIT: [&str; 2] =
    ["capture_to_frame_published", "frame_published_to_pose"];

/// Pipeline frame counters (scalars, unit `frames`).
pub const FRAME_COUNTERS: [&str; 3] = [
    "frames_captured",
    "frames_without_pose",
    "frames_without_command",
];

/// Compute operations (distributions, unit `ns`).
pub const COMPUTE_OPS: [&str; 8] = [
    "render_frame",
    "detect_and_pose",
    "detect_and_pose_after_idle",
    "detect_and_pose_full_search",
    "controller_step",
    "plant_step",
    "clock_read",
    "opencv-baseline",
];

/// `transport/<transport>/<wake>/<bytes>/latency`: one-way latency, ns.
pub fn transport_latency(t: TransportKind, w: WakeMode, payload_bytes: usize) -> String {
    format!(
        "transport/{}/{}/{payload_bytes}/latency",
        t.name(),
        w.name()
    )
}

/// `transport/<transport>/<wake>/<bytes>/rate`: messages per second.
pub fn transport_rate(t: TransportKind, w: WakeMode, payload_bytes: usize) -> String {
    format!("transport/{}/{}/{payload_bytes}/rate", t.name(), w.name())
}

/// `pipeline/<variant>/<hop>`: hop latency, ns; the variant is e.g. `30fps` or `30fps-rt`.
pub fn pipeline_hop(variant: &str, hop: &str) -> String {
    format!("pipeline/{variant}/{hop}")
}

/// `pipeline/<variant>/<counter>`: a frame counter or rate.
pub fn pipeline_scalar(variant: &str, name: &str) -> String {
    format!("pipeline/{variant}/{name}")
}

/// `compute/<op>`: time per operation, ns.
pub fn compute(op: &str) -> String {
    format!("compute/{op}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_read_as_documented() {
        assert_eq!(
            transport_latency(TransportKind::ZeroCopy, WakeMode::Busy, 64),
            "transport/zero-copy/busy/64/latency"
        );
        assert_eq!(
            pipeline_hop("30fps", "capture_to_command"),
            "pipeline/30fps/capture_to_command"
        );
        assert_eq!(
            pipeline_scalar("120fps", "achieved_fps"),
            "pipeline/120fps/achieved_fps"
        );
        assert_eq!(compute("plant_step"), "compute/plant_step");
    }
}

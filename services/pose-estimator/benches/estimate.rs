//! Per-frame cost of LED detection + pose, and of rendering, at 640x480 and 1280x720.
//!
//! `cargo bench -p keepsight-pose-estimator --bench estimate`
//!
//! Besides criterion's statistics of the batch means, each benchmark prints the median and
//! 99th percentile of single calls (timed one by one in `iter_custom`).

// `criterion_group!` and `criterion_main!` generate functions without doc comments.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use keepsight_camera::{FrameRequest, SyntheticCamera};
use keepsight_config::Config;
use keepsight_msgs::{FrameHeader, Pose2};
use keepsight_pose_estimator::PoseEstimator;
use keepsight_pose_estimator::eval::quantile;
use std::hint::black_box;
use std::time::{Duration, Instant};

fn config_at(width_px: u32, height_px: u32) -> Config {
    let mut c = Config::default();
    c.camera.width_px = width_px;
    c.camera.height_px = height_px;
    c
}

/// Times every call of `f` and reports the per-call median and p99 once criterion is done.
fn per_call(c: &mut Criterion, name: &str, mut f: impl FnMut()) {
    let mut calls_us: Vec<f64> = Vec::new();
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let t = Instant::now();
                f();
                let dt = t.elapsed();
                total += dt;
                calls_us.push(dt.as_secs_f64() * 1e6);
            }
            total
        })
    });
    if calls_us.is_empty() {
        return; // filtered out on the command line
    }
    println!(
        "{name}: per call median {:.1} us, p99 {:.1} us ({} calls)",
        quantile(&calls_us, 0.5),
        quantile(&calls_us, 0.99),
        calls_us.len()
    );
}

fn frame(config: &Config, pose: Pose2) -> (FrameHeader, Vec<u8>) {
    let mut camera = SyntheticCamera::new(config);
    let (f, pixels) = camera.render_owned(&FrameRequest {
        pose,
        ..Default::default()
    });
    (f.header, pixels.to_vec())
}

fn benches(c: &mut Criterion) {
    // As in the service: one OpenCV thread, no oversubscription next to the other processes.
    opencv::core::set_num_threads(1).expect("set OpenCV threads");
    let pose = Pose2 {
        x_m: -1.7,
        y_m: 0.4,
        psi_rad: -0.1,
    };
    for (w, h) in [(640, 480), (1280, 720)] {
        let config = config_at(w, h);
        let (header, pixels) = frame(&config, pose);
        let mut estimator = PoseEstimator::new(&config).expect("estimator");
        assert!(estimator.estimate(&pixels, &header).valid);
        per_call(c, &format!("detect+pose tracked {w}x{h}"), || {
            black_box(estimator.estimate(black_box(&pixels), &header));
        });
        let mut estimator = PoseEstimator::new(&config).expect("estimator");
        per_call(c, &format!("detect+pose full frame {w}x{h}"), || {
            estimator.reset();
            black_box(estimator.estimate(black_box(&pixels), &header));
        });
        let mut camera = SyntheticCamera::new(&config);
        let mut seq = 0;
        per_call(c, &format!("render {w}x{h}"), || {
            seq += 1;
            black_box(camera.render_owned(&FrameRequest {
                seq,
                pose,
                ..Default::default()
            }));
        });
    }
}

criterion_group! {
    name = estimate;
    config = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    targets = benches
}
criterion_main!(estimate);

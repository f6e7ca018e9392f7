//! Accuracy tables of the pose estimators on frames rendered by the synthetic camera.
//!
//! `cargo run --release -p keepsight-pose-estimator --example accuracy [-- POSES]`
//!
//! 1. Estimator x distance x noise level over the visible annulus (r in [r*, 2 r*], robot
//!    within 70 deg of the landmark normal, every LED at least 10 px inside the image).
//! 2. The radial line (robot within 10 deg of the normal, where mode 5 drives), per distance.
//! 3. The EKF against each frame on its own, along driven trajectories with the commands.

use keepsight_camera::{FrameRequest, RobotMotion, SyntheticCamera};
use keepsight_config::{Config, PoseFilter, PoseMethod};
use keepsight_geometry::Polar;
use keepsight_geometry::unicycle::exact_arc;
use keepsight_msgs::Pose2;
use keepsight_pose_estimator::PoseEstimator;
use keepsight_pose_estimator::eval::{AnnulusSpec, PoseError, annulus_poses, quantile};

/// A named change of the synthetic camera's noise.
struct NoiseLevel {
    name: &'static str,
    apply: fn(&mut Config),
}

const NOISE_LEVELS: [NoiseLevel; 3] = [
    NoiseLevel {
        name: "low (read 0.5 DN, no shot)",
        apply: |c| {
            c.camera.synthetic.read_noise_dn = 0.5;
            c.camera.synthetic.shot_noise = false;
        },
    },
    NoiseLevel {
        name: "default (shot + read 2 DN)",
        apply: |_| {},
    },
    NoiseLevel {
        name: "high (shot + read 6 DN, bg 40 DN)",
        apply: |c| {
            c.camera.synthetic.read_noise_dn = 6.0;
            c.camera.synthetic.background_dn = 40.0;
        },
    },
];

const METHODS: [PoseMethod; 2] = [PoseMethod::Homography, PoseMethod::IppeSquare];

/// One estimate against the truth: distance r / r*, error (None if invalid), centroid sq. error.
struct Sample {
    r_ratio: f64,
    error: Option<PoseError>,
    centroid_sq_px: Option<f64>,
}

fn estimate_poses(config: &Config, poses: &[Pose2]) -> Vec<Sample> {
    let mut camera = SyntheticCamera::new(config);
    let mut estimator = PoseEstimator::new(config).expect("estimator");
    poses
        .iter()
        .enumerate()
        .map(|(seq, pose)| {
            let request = FrameRequest {
                seq: seq as u64,
                pose: *pose,
                ..Default::default()
            };
            let (frame, pixels) = camera.render_owned(&request);
            estimator.reset();
            let est = estimator.estimate(pixels, &frame.header);
            let centroid_sq_px = (est.leds_found == 4
                && est.reason != keepsight_msgs::PoseInvalidReason::TooManyBlobs)
                .then(|| {
                    est.leds_px
                        .iter()
                        .zip(frame.leds_px)
                        .map(|(d, t)| {
                            let t = t.expect("visible");
                            (d[0] as f64 - t[0]).powi(2) + (d[1] as f64 - t[1]).powi(2)
                        })
                        .sum::<f64>()
                        / 4.0
                });
            Sample {
                r_ratio: Polar::of(pose).r_m / config.r_star_m(),
                error: est.valid.then(|| PoseError::of(&est.pose, pose)),
                centroid_sq_px,
            }
        })
        .collect()
}

fn row(label: &str, samples: &[&Sample]) {
    let ok: Vec<PoseError> = samples.iter().filter_map(|s| s.error).collect();
    let pos: Vec<f64> = ok.iter().map(|e| e.position_m * 1e3).collect();
    let hd: Vec<f64> = ok.iter().map(|e| e.heading_rad.to_degrees()).collect();
    let c: Vec<f64> = samples.iter().filter_map(|s| s.centroid_sq_px).collect();
    let centroid = if c.is_empty() {
        "-".to_owned()
    } else {
        format!("{:.3}", (c.iter().sum::<f64>() / c.len() as f64).sqrt())
    };
    println!(
        "| {label} | {} | {} | {:.1} | {:.1} | {:.3} | {:.3} | {centroid} |",
        samples.len(),
        samples.len() - ok.len(),
        quantile(&pos, 0.5),
        quantile(&pos, 0.95),
        quantile(&hd, 0.5),
        quantile(&hd, 0.95),
    );
}

const HEADER: &str = "| n | invalid | pos median mm | pos p95 mm | heading median deg | heading p95 deg | centroid RMS px |";
const RULE: &str = "|---|---|---|---|---|---|---|";

/// Tables 1 and 2 judge single frames, so the filter is off there.
fn single_frame(base: &Config) -> Config {
    let mut c = base.clone();
    c.estimator.filter = PoseFilter::None;
    c
}

fn annulus_table(base: &Config, count: usize) {
    let base = &single_frame(base);
    let spec = AnnulusSpec {
        r_min_m: base.r_star_m(),
        r_max_m: base.r_max_m(),
        max_view_angle_rad: 70f64.to_radians(),
        image_margin_px: 10.0,
    };
    let poses = annulus_poses(&spec, &base.camera.intrinsics(), &base.landmark(), count, 0);
    println!("## 1. Annulus, {count} poses per noise level (view angle <= 70 deg)\n");
    println!("| estimator | noise | r / r* {HEADER}\n|---|---|---{RULE}");
    let bands = [(1.0, 4.0 / 3.0), (4.0 / 3.0, 5.0 / 3.0), (5.0 / 3.0, 2.0)];
    for method in METHODS {
        for noise in &NOISE_LEVELS {
            let mut config = base.clone();
            config.estimator.method = method;
            (noise.apply)(&mut config);
            let samples = estimate_poses(&config, &poses);
            for (lo, hi) in bands {
                let sel: Vec<&Sample> = samples
                    .iter()
                    .filter(|s| s.r_ratio >= lo && s.r_ratio <= hi)
                    .collect();
                row(
                    &format!("{method:?} | {} | {lo:.2}-{hi:.2}", noise.name),
                    &sel,
                );
            }
            let all: Vec<&Sample> = samples.iter().collect();
            row(&format!("{method:?} | {} | all", noise.name), &all);
        }
    }
}

fn radial_table(base: &Config, count: usize) {
    let base = &single_frame(base);
    println!(
        "\n## 2. Radial line (view angle <= 10 deg), default noise, {count} poses per distance\n"
    );
    println!("| estimator | r / r* {HEADER}\n|---|---{RULE}");
    for method in METHODS {
        let mut config = base.clone();
        config.estimator.method = method;
        for ratio in [1.0, 1.5, 2.0] {
            let r = ratio * base.r_star_m();
            let spec = AnnulusSpec {
                r_min_m: r,
                r_max_m: r,
                max_view_angle_rad: 10f64.to_radians(),
                image_margin_px: 10.0,
            };
            let poses = annulus_poses(
                &spec,
                &config.camera.intrinsics(),
                &config.landmark(),
                count,
                3,
            );
            let samples = estimate_poses(&config, &poses);
            row(
                &format!("{method:?} | {ratio:.1}"),
                &samples.iter().collect::<Vec<_>>(),
            );
        }
    }
}

/// One step of a driven trajectory: the true pose at the frame, the commanded velocities
/// from this frame on, and the true velocities (commands with slip).
struct Step {
    pose: Pose2,
    command: RobotMotion,
    actual: RobotMotion,
}

/// A trajectory like the controller's: T-curve segments holding the landmark at a bearing of
/// +-20 deg (omega = v sin(phi) / r, paper eq. (4)), driving out and in, and rotations in
/// place between them. The plant slips: it realises 95 % of v and 105 % of omega.
fn drive(start: Pose2, fps: f64, seconds: f64) -> Vec<Step> {
    let dt = 1.0 / fps;
    let mut pose = start;
    let mut steps = Vec::new();
    for k in 0..(seconds * fps) as usize {
        let t = k as f64 * dt;
        let polar = Polar::of(&pose);
        let segment = (t / 2.5) as usize % 4;
        let command = match segment {
            // Drive out (backward), then in (forward), along T-curves.
            0 | 2 => {
                let v = if segment == 0 { -0.15 } else { 0.15 };
                RobotMotion {
                    v_mps: v,
                    omega_radps: v * polar.phi_rad.sin() / polar.r_m,
                }
            }
            // Rotate in place towards the other side of the image.
            _ => RobotMotion {
                v_mps: 0.0,
                omega_radps: if polar.phi_rad > 0.0 { 0.3 } else { -0.3 },
            },
        };
        let actual = RobotMotion {
            v_mps: 0.95 * command.v_mps,
            omega_radps: 1.05 * command.omega_radps,
        };
        steps.push(Step {
            pose,
            command,
            actual,
        });
        pose = exact_arc(&pose, actual.v_mps, actual.omega_radps, dt);
    }
    steps
}

fn ekf_table(base: &Config) {
    println!(
        "\n## 3. Temporal filter along driven trajectories (default noise, 30 fps, T-curves and \
         rotations, plant slip 5 %)\n"
    );
    println!("| estimator | filter {HEADER}\n|---|---{RULE}");
    let starts: Vec<Pose2> = [
        (1.4, 0.35, 0.35),
        (1.6, -0.5, -0.35),
        (1.3, 0.1, 0.35),
        (1.5, -0.2, -0.35),
    ]
    .iter()
    .map(|&(r, a, phi): &(f64, f64, f64)| {
        let theta = std::f64::consts::PI + a;
        Polar::to_pose(r, theta, std::f64::consts::PI + theta - phi)
    })
    .collect();
    let variants = [
        (PoseFilter::None, true, "none"),
        (PoseFilter::Ekf, true, "ekf"),
        (PoseFilter::Ekf, false, "ekf, no commands fed"),
    ];
    for method in METHODS {
        for (filter, feed, label) in variants {
            let mut config = base.clone();
            config.estimator.method = method;
            config.estimator.filter = filter;
            let mut samples = Vec::new();
            for start in &starts {
                let mut camera = SyntheticCamera::new(&config);
                let mut estimator = PoseEstimator::new(&config).expect("estimator");
                let fps = config.camera.fps;
                for (seq, step) in drive(*start, fps, 10.0).into_iter().enumerate() {
                    let t = (seq as f64 / fps * 1e9) as u64;
                    let request = FrameRequest {
                        seq: seq as u64,
                        capture_time_ns: t,
                        pose: step.pose,
                        motion: step.actual,
                    };
                    let (frame, pixels) = camera.render_owned(&request);
                    let est = estimator.estimate(pixels, &frame.header);
                    if feed {
                        estimator.on_command(step.command.v_mps, step.command.omega_radps, t);
                    }
                    if seq >= 30 {
                        samples.push(Sample {
                            r_ratio: Polar::of(&step.pose).r_m / config.r_star_m(),
                            error: est.valid.then(|| PoseError::of(&est.pose, &step.pose)),
                            centroid_sq_px: None,
                        });
                    }
                }
            }
            row(
                &format!("{method:?} | {label}"),
                &samples.iter().collect::<Vec<_>>(),
            );
        }
    }
}

fn main() {
    let count: usize = std::env::args()
        .nth(1)
        .map_or(600, |s| s.parse().expect("POSES must be a number"));
    let base = Config::default();
    println!(
        "# Pose accuracy: landmark side {} m, {}x{} px, hfov {} deg, r* = {} m\n",
        base.landmark.side_m,
        base.camera.width_px,
        base.camera.height_px,
        base.camera.hfov_deg,
        base.r_star_m()
    );
    annulus_table(&base, count);
    radial_table(&base, count / 3);
    ekf_table(&base);
}

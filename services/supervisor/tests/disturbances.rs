//! Actuation noise and wheel slip: the loop still converges, the landmark stays in view,
//! and mode 5 rejects the theta disturbances instead of chattering back to modes 1/3.

mod common;

use common::{is_s_curve, load, run};
use keepsight_msgs::ControlMode;

#[test]
fn noisy_slipping_plant_converges_without_mode_5_chattering() {
    for law in ["ideal", "five-mode"] {
        for seed in 1..=4u64 {
            let cfg = load(
                "paper.toml",
                law,
                &[
                    "plant.actuation_noise_fraction=0.05".into(),
                    "plant.wheel_slip_fraction=0.1".into(),
                    format!("scenario.seed={seed}"),
                ],
            );
            let (sim, m) = run(&cfg);
            let ctx = format!("{law} seed {seed}: {:?}", m.mode_sequence);
            assert!(m.goal_reached, "{ctx}");
            assert!(m.final_radial_error_m < 0.01, "{ctx}");
            assert!(m.final_theta_error_deg < 0.5, "{ctx}");
            assert_eq!(m.fov_violation_frames + sim.fov_violation_steps, 0, "{ctx}");
            let radial = m
                .mode_sequence
                .iter()
                .position(|&x| x == ControlMode::Radial)
                .expect("mode 5");
            assert!(
                !m.mode_sequence[radial..].iter().any(|&x| is_s_curve(x)),
                "{ctx}"
            );
        }
    }
}

//! Rehearsals (the tracked estimate run on a copy of the last frame's tracked region before
//! the next frame is due) leave no trace, and take the whole path.

mod common;

use common::{pipeline, render};
use keepsight_config::{Config, PoseFilter};
use keepsight_geometry::unicycle::exact_arc;
use keepsight_msgs::Pose2;
use keepsight_pose_estimator::eval::PoseError;

/// The poses of a drive towards the landmark, with one turn away from it (the landmark
/// leaves the image: no track, nothing to rehearse) and back.
fn drive() -> Vec<Pose2> {
    let mut pose = Pose2 {
        x_m: -2.0,
        y_m: 0.4,
        psi_rad: -0.1,
    };
    let mut poses = Vec::new();
    for seq in 0..40 {
        poses.push(pose);
        pose = exact_arc(&pose, 0.2, 0.05, 1.0 / 30.0);
        if seq == 20 {
            poses.push(Pose2 {
                psi_rad: pose.psi_rad + 2.0,
                ..pose
            });
        }
    }
    poses
}

#[test]
fn rehearsals_between_frames_change_no_estimate() {
    for filter in [PoseFilter::None, PoseFilter::Ekf] {
        let mut config = Config::default();
        config.estimator.filter = filter;
        let (mut camera, mut plain) = pipeline(&config);
        let (_, mut rehearsing) = pipeline(&config);
        let mut rehearsed = 0;
        for (seq, pose) in drive().into_iter().enumerate() {
            let seq = seq as u64;
            let (frame, pixels) = render(&mut camera, pose, seq);
            let a = plain.estimate(pixels, &frame.header);
            let b = rehearsing.estimate(pixels, &frame.header);
            assert_eq!(
                a, b,
                "{filter:?} frame {seq}: a rehearsal changed the estimate"
            );
            rehearsing.keep_for_rehearsal(pixels, &frame.header);
            // Commands keep the EKF filtering; one arrives before each rehearsal.
            for e in [&mut plain, &mut rehearsing] {
                e.on_command(0.2, 0.05, seq * 33_333_333 + 10_000_000);
            }
            match rehearsing.rehearse() {
                Some(r) => {
                    assert!(a.valid, "{filter:?} frame {seq}: rehearsed a lost track");
                    assert!(r.valid, "{filter:?} frame {seq}: {}", r.reason);
                    rehearsed += 1;
                }
                None => assert!(
                    !a.valid,
                    "{filter:?} frame {seq}: a tracked frame was not kept"
                ),
            }
        }
        assert!(rehearsed >= 35, "{filter:?}: only {rehearsed} rehearsals");
    }
}

#[test]
fn a_rehearsal_finds_the_leds_of_the_kept_region_where_the_frame_had_them() {
    let mut config = Config::default();
    config.estimator.filter = PoseFilter::None;
    let (mut camera, mut estimator) = pipeline(&config);
    assert!(estimator.rehearse().is_none(), "nothing kept yet");
    let pose = Pose2 {
        x_m: -1.6,
        y_m: 0.3,
        psi_rad: -0.05,
    };
    for seq in 0..2 {
        let (frame, pixels) = render(&mut camera, pose, seq);
        let estimate = estimator.estimate(pixels, &frame.header);
        assert!(estimate.valid, "{}", estimate.reason);
        estimator.keep_for_rehearsal(pixels, &frame.header);
        // Only the tracked region was copied: the rehearsal is a tracked estimate that finds
        // the same LEDs and (within the noise of a different background sample) the pose.
        let rehearsal = estimator.rehearse().expect("a tracked frame is kept");
        assert!(rehearsal.valid, "{}", rehearsal.reason);
        for (r, e) in rehearsal.leds_px.iter().zip(estimate.leds_px) {
            assert!((r[0] - e[0]).abs() < 0.05 && (r[1] - e[1]).abs() < 0.05);
        }
        assert!(PoseError::of(&rehearsal.pose, &estimate.pose).position_m < 1e-3);
    }
    // After a reset (the camera restarted) nothing is left to rehearse.
    estimator.reset();
    assert!(estimator.rehearse().is_none());
}

//! Rehearsals in a real realtime run: the camera announces each frame on `camera/frame`'s
//! event service before it captures it, the pose estimator passes the announcement on on
//! `vision/pose`, and `camera.rehearsal_lead_ms = 0` turns it off. Observed by a listener of
//! this test process joined to the run's namespace.

use keepsight_e2e::Sandbox;
use keepsight_ipc::{Participant, RunNamespace, WaitInput, Wake, run_wait_loop};
use keepsight_msgs::topics;
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

const PAPER: &str = "configs/paper.toml";

/// What one topic's event service carried while the test listened.
#[derive(Debug, Default)]
struct Seen {
    samples: u32,
    announcements: u32,
    /// Samples that came with no announcement since the sample before.
    unannounced: u32,
}

/// Listens on `camera/frame` and `vision/pose` of a realtime run (started with `args`) for
/// `listen`, then stops the run; returns what each topic carried.
fn observe(sb: &Sandbox, name: &str, args: &[&str], listen: Duration) -> [Seen; 2] {
    let (mut run, root) =
        sb.spawn_ready_realtime_run_with(name, PAPER, args, Duration::from_secs(30));
    let run_id = root.file_name().unwrap().to_string_lossy().into_owned();
    let ns = RunNamespace::with_base(&run_id, sb.ipc.path()).unwrap();
    let mut seen = [Seen::default(), Seen::default()];
    {
        let me = Participant::join(&ns, "rehearsal-observer").unwrap();
        let frames = me
            .topic_listener(topics::CAMERA_FRAME.name(), &topics::FRAME_QOS)
            .unwrap();
        let poses = me
            .topic_listener(topics::VISION_POSE.name(), &topics::SMALL_MESSAGE_QOS)
            .unwrap();
        let inputs = [WaitInput::new(0, &frames), WaitInput::new(1, &poses)];
        let mut announced = [false; 2];
        let start = Instant::now();
        run_wait_loop(&inputs, Some(Duration::from_millis(50)), |wake| {
            match wake {
                Wake::Data(i) => {
                    seen[i].samples += 1;
                    if !announced[i] {
                        seen[i].unannounced += 1;
                    }
                    announced[i] = false;
                }
                Wake::Rehearse(i) => {
                    seen[i].announcements += 1;
                    announced[i] = true;
                }
                Wake::Deadline(_) | Wake::PublisherDied(_) | Wake::Tick => {}
            }
            if start.elapsed() < listen {
                ControlFlow::Continue(())
            } else {
                ControlFlow::Break(())
            }
        })
        .unwrap();
    }
    unsafe { libc::kill(run.id() as i32, libc::SIGINT) };
    let status = run.wait().unwrap();
    assert!(
        status.code().is_some(),
        "the run ended by a signal: {status}"
    );
    seen
}

#[test]
fn the_camera_announces_each_frame_and_the_estimator_each_pose() {
    let sb = Sandbox::new();
    let [frames, poses] = observe(&sb, "announced", &[], Duration::from_secs(3));
    // 30 fps for 3 s. A frame whose announcement was still pending when the frame came is
    // reported as the frame alone (the wait loop reports data over an announcement), so
    // allow a few of those on a loaded machine.
    for (what, seen) in [("camera/frame", &frames), ("vision/pose", &poses)] {
        assert!(seen.samples >= 45, "{what}: {seen:?}");
        assert!(
            seen.announcements + 10 >= seen.samples,
            "{what}: most samples are announced: {seen:?}"
        );
        assert!(
            seen.unannounced <= seen.samples / 5,
            "{what}: an announcement comes before each sample: {seen:?}"
        );
    }
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

#[test]
fn rehearsals_switched_off_announce_nothing() {
    let sb = Sandbox::new();
    let args = ["--set", "camera.rehearsal_lead_ms=0"];
    let [frames, poses] = observe(&sb, "silent", &args, Duration::from_secs(2));
    assert!(
        frames.samples >= 30 && poses.samples >= 30,
        "{frames:?} {poses:?}"
    );
    assert_eq!(frames.announcements, 0, "{frames:?}");
    assert_eq!(poses.announcements, 0, "{poses:?}");
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

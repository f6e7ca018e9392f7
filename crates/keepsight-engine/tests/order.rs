//! The engine's messages come in the five-process lockstep order with the same linkage
//! (frame k from state k, pose k from frame k, command k from pose k, the plant's period,
//! state k + 1 applying command k), for both pose sources.

use keepsight_engine::{Engine, Message};
use keepsight_msgs::ControlMode;
use std::ops::ControlFlow;
use std::path::PathBuf;

fn paper(overrides: &[&str]) -> keepsight_config::Config {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/paper.toml");
    let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    keepsight_config::load(&path, &ov).expect("paper.toml loads")
}

/// Runs up to `frames` frames and returns the message kinds in order, checking linkage.
fn run(config: &keepsight_config::Config, frames: u64) -> (Vec<char>, bool) {
    let mut engine = Engine::new(config).expect("engine builds");
    let mut kinds = Vec::new();
    let (mut state_seq, mut last_command_seq) = (None, None);
    let mut done = false;
    engine
        .run(&mut |m: Message<'_>| {
            match m {
                Message::State(s) => {
                    kinds.push('S');
                    assert_eq!(state_seq.map_or(0, |k: u64| k + 1), s.seq);
                    assert_eq!(s.time_ns, s.time_ns.div_ceil(1_000_000) * 1_000_000);
                    if let Some(c) = last_command_seq {
                        assert_eq!(s.applied_command_seq, c, "state applies the last command");
                        assert_eq!(s.applied_source_frame_seq, s.seq - 1);
                    }
                    state_seq = Some(s.seq);
                    if s.seq >= frames || done {
                        return ControlFlow::Break(());
                    }
                }
                Message::Frame(h) => {
                    kinds.push('F');
                    assert_eq!(Some(h.seq), state_seq);
                    assert_eq!(Some(h.plant_state_seq), state_seq);
                }
                Message::Pose(p) => {
                    kinds.push('P');
                    assert_eq!(Some(p.frame_seq), state_seq);
                }
                Message::Command(c) => {
                    kinds.push('C');
                    assert_eq!(Some(c.source_frame_seq), state_seq);
                    last_command_seq = Some(c.seq);
                    done |= c.mode == ControlMode::Done;
                }
                Message::Status(_) => kinds.push('T'),
                Message::PlantStep(_) => {
                    if kinds.last() != Some(&'.') {
                        kinds.push('.');
                    }
                }
            }
            ControlFlow::Continue(())
        })
        .expect("runs");
    (kinds, done)
}

#[test]
fn vision_frames_come_between_state_and_pose() {
    let (kinds, _) = run(&paper(&[]), 3);
    let text: String = kinds.into_iter().collect();
    assert_eq!(text, "SFPCT.SFPCT.SFPCT.S");
}

#[test]
fn ground_truth_has_no_frames_and_reaches_the_goal() {
    let config = paper(&["controller.estimator=\"ground-truth\""]);
    let (kinds, _) = run(&config, 2);
    assert_eq!(kinds.into_iter().collect::<String>(), "SPCT.SPCT.S");
    let (_, done) = run(&config, 3_000);
    assert!(done, "the paper scenario converges with ground truth");
}

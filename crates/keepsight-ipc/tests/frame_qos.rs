//! Frame ports with caller-given delivery settings (a node's own frame topic outside the
//! pipeline's table), quiet sends and polled subscribers: in one process, real iceoryx2
//! shared memory.

use keepsight_ipc::{IpcError, Participant, RunNamespace, Topic, TopicQos};
use keepsight_msgs::topics;

fn scratch(tag: &str) -> (tempfile::TempDir, RunNamespace) {
    let base = tempfile::tempdir().unwrap();
    let id = format!("q{}-{tag}", std::process::id());
    let ns = RunNamespace::with_base(&id, base.path()).unwrap();
    (base, ns)
}

/// A node's own frame topic: `camera/frame`'s delivery with one subscriber.
const PAYLOAD: Topic<[u8]> = topics::CAMERA_FRAME
    .renamed("bench/payload")
    .with_qos(TopicQos {
        max_subscribers: 1,
        ..topics::FRAME_QOS
    });

#[test]
fn large_payload_with_custom_qos_arrives_in_place() {
    let (_base, ns) = scratch("large");
    {
        let me = Participant::join(&ns, "bench").unwrap();
        let len = 1280 * 720 * 3;
        let publisher = me.frame_publisher(PAYLOAD, len).unwrap();
        let subscriber = me.frame_subscriber(PAYLOAD).unwrap();
        assert_eq!(publisher.max_frame_bytes(), len);

        let mut loan = publisher.loan(len, 7).unwrap();
        loan.pixels_mut()[len - 1] = 9;
        loan.header_mut().seq = 42;
        loan.header_mut().publish_time_ns = 1234;
        assert_eq!(loan.send().unwrap(), 1);

        let frame = subscriber.latest().unwrap().expect("frame delivered");
        assert_eq!(frame.header().seq, 42);
        assert_eq!(frame.header().publish_time_ns, 1234);
        assert_eq!(frame.pixels().len(), len);
        assert!(frame.pixels()[..len - 1].iter().all(|&b| b == 7));
        assert_eq!(frame.pixels()[len - 1], 9);
        drop(frame);

        let too_large = publisher.loan(len + 1, 0).map(|_| ());
        assert!(matches!(too_large, Err(IpcError::FrameTooLarge { .. })));
    }
    ns.remove_all().unwrap();
}

#[test]
fn quiet_send_delivers_without_waking() {
    let (_base, ns) = scratch("quiet");
    {
        let me = Participant::join(&ns, "bench").unwrap();
        let publisher = me.frame_publisher(PAYLOAD, 64).unwrap();
        let subscriber = me.frame_subscriber(PAYLOAD).unwrap();
        for seq in 0..3 {
            let mut loan = publisher.loan(64, seq as u8).unwrap();
            loan.header_mut().seq = seq;
            assert_eq!(loan.send_quiet().unwrap(), 1);
            let frame = subscriber.latest().unwrap().expect("frame delivered");
            assert_eq!(frame.header().seq, seq);
        }
        assert!(subscriber.latest().unwrap().is_none());
        // No notification was sent: the listener has nothing pending.
        let mut events = 0;
        keepsight_ipc::Wakeable::listener(&subscriber)
            .expect("a frame subscriber has a listener")
            .try_wait(|_| events += 1)
            .unwrap();
        assert_eq!(events, 0);
    }
    ns.remove_all().unwrap();
}

#[test]
fn a_polled_subscriber_receives_everything_and_cannot_be_waited_on() {
    let (_base, ns) = scratch("polled");
    {
        let me = Participant::join(&ns, "observer").unwrap();
        let publisher = me.publisher(topics::PLANT_STATE).unwrap();
        let woken = me.subscriber(topics::PLANT_STATE).unwrap();
        let polled = me.polled_subscriber(topics::PLANT_STATE).unwrap();
        assert!(keepsight_ipc::Wakeable::listener(&polled).is_none());
        for seq in 0..5 {
            let state = keepsight_msgs::PlantState {
                seq,
                ..Default::default()
            };
            assert_eq!(publisher.send(state).unwrap(), 2);
        }
        let mut seqs = Vec::new();
        assert_eq!(polled.drain(|s| seqs.push(s.seq)).unwrap(), 5);
        assert_eq!(seqs, vec![0, 1, 2, 3, 4]);
        // The subscriber with a listener was notified as before.
        let mut events = 0;
        keepsight_ipc::Wakeable::listener(&woken)
            .expect("listener")
            .try_wait(|_| events += 1)
            .unwrap();
        assert!(events > 0);
        // A polled subscriber is refused as a wait-loop input, naming its topic.
        let inputs = [keepsight_ipc::WaitInput::new((), &polled)];
        let err = keepsight_ipc::run_wait_loop(&inputs, None, |_| std::ops::ControlFlow::Break(()))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("plant/state") && err.contains("polled"),
            "{err}"
        );
    }
    ns.remove_all().unwrap();
}

/// The wake-ups of one pass of the wait loop over `input`.
fn one_pass<K: Copy + std::fmt::Debug>(
    input: keepsight_ipc::WaitInput<'_, K>,
) -> Vec<keepsight_ipc::Wake<K>> {
    let mut wakes = Vec::new();
    keepsight_ipc::run_wait_loop(&[input], None, |w| {
        wakes.push(w);
        std::ops::ControlFlow::Break(())
    })
    .unwrap();
    wakes
}

#[test]
fn an_announcement_wakes_a_rehearsal_carries_nothing_and_data_wins_over_it() {
    use keepsight_ipc::{WaitInput, Wake};
    let (_base, ns) = scratch("announce");
    {
        let me = Participant::join(&ns, "camera").unwrap();
        let frames = me.frame_publisher(PAYLOAD, 64).unwrap();
        let subscriber = me.frame_subscriber(PAYLOAD).unwrap();
        frames.announce().unwrap();
        assert_eq!(
            one_pass(WaitInput::new((), &subscriber)),
            [Wake::Rehearse(())]
        );
        assert!(
            subscriber.latest().unwrap().is_none(),
            "an announcement carries no frame"
        );
        // An announcement and a frame pending together: the frame is what the loop reports.
        frames.announce().unwrap();
        frames.loan(64, 1).unwrap().send().unwrap();
        assert_eq!(one_pass(WaitInput::new((), &subscriber)), [Wake::Data(())]);
        assert!(subscriber.latest().unwrap().is_some());

        // A typed publisher: the rehearsed loan goes back unsent, every time.
        let poses = me.publisher(topics::VISION_POSE).unwrap();
        let pose_subscriber = me.subscriber(topics::VISION_POSE).unwrap();
        for _ in 0..10 {
            poses.rehearse_loan().unwrap();
        }
        poses.announce().unwrap();
        assert_eq!(
            one_pass(WaitInput::new((), &pose_subscriber)),
            [Wake::Rehearse(())]
        );
        assert_eq!(pose_subscriber.drain(|_| {}).unwrap(), 0);
        poses.send(Default::default()).unwrap();
        assert_eq!(pose_subscriber.drain(|_| {}).unwrap(), 1);
    }
    ns.remove_all().unwrap();
}

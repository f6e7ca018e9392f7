//! Shared-memory sizing and delivery semantics per topic. Every process of a run uses this
//! one table, so the services they open or create always agree.

use keepsight_msgs::topics;

/// Delivery settings of one topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicQos {
    /// Publishers the topic admits at once.
    pub max_publishers: usize,
    /// Subscribers the topic admits at once.
    pub max_subscribers: usize,
    /// Queue depth per subscriber (older samples are overwritten: safe overflow).
    pub subscriber_buffer: usize,
    /// Samples one subscriber may hold at once.
    pub subscriber_borrowed: usize,
    /// Samples delivered to a subscriber that joins late.
    pub history: usize,
    /// Samples a publisher may have loaned at once.
    pub publisher_loans: usize,
    /// Nodes that may open the topic.
    pub max_nodes: usize,
}

/// The settings of `topic`. Frames keep only the latest (buffer 1, no history);
/// `control/command` admits the run's controller and one spare publisher slot, so that a
/// process outside the run holding a slot cannot lock a restarting controller out (its
/// commands are dropped by every subscriber: they lack the run's token).
pub fn qos_for(topic: &str) -> TopicQos {
    // Small messages: a deep queue, so an observer such as the recorder loses nothing even
    // when a lockstep run produces thousands of frames per second and the observer is
    // briefly descheduled (about 1 s of frames at 2 000 fps).
    let small = TopicQos {
        max_publishers: 2,
        max_subscribers: 5,
        subscriber_buffer: 2048,
        subscriber_borrowed: 2,
        history: 1,
        publisher_loans: 2,
        max_nodes: 16,
    };
    match topic {
        topics::CAMERA_FRAME => TopicQos {
            max_publishers: 1,
            max_subscribers: 3,
            subscriber_buffer: 1,
            subscriber_borrowed: 1,
            history: 0,
            publisher_loans: 1,
            max_nodes: 8,
        },
        topics::CONTROL_COMMAND => TopicQos {
            max_publishers: 2,
            ..small
        },
        _ => small,
    }
}

/// Number of payload chunks a publisher of `topic` preallocates (iceoryx2 0.10 sizing:
/// subscribers x (buffer + borrowed) + history + loans).
pub fn chunks_per_publisher(topic: &str) -> usize {
    let q = qos_for(topic);
    q.max_subscribers * (q.subscriber_buffer + q.subscriber_borrowed)
        + q.history
        + q.publisher_loans
}

//! Typed ports: a publisher paired with a notifier, and a subscriber paired with a listener,
//! over a pub-sub service and an event service of the same name.

use crate::error::IpcError;
use crate::namespace::RunNamespace;
use crate::origin::{Admission, Credentials};
use crate::qos::{PublisherPolicy, Topic, TopicQos};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::sample_mut::SampleMut;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use keepsight_msgs::{FrameHeader, FrameUserHeader, SampleOrigin};
use std::fmt::Debug;
use std::time::Duration;

/// The iceoryx2 service variant keepsight uses between processes.
pub type Ipc = ipc::Service;

/// Event id sent after every published sample.
pub const DATA_EVENT: EventId = EventId::new(1);
/// Event id iceoryx2 sends when a dead publisher's notifier is cleaned up.
pub const PUBLISHER_DEAD_EVENT: EventId = EventId::new(2);
/// Event id a publisher sends shortly before its next sample is due, so that the subscribers
/// rehearse their hot path while the CPU is still awake ([`crate::Wake::Rehearse`]).
pub const REHEARSAL_EVENT: EventId = EventId::new(3);
const MAX_EVENT_ID: usize = 3;

/// One process's membership in a run: an iceoryx2 node in the run's namespace. Dropped as
/// the last node of a namespace that a joining process created (a service started on its
/// own, not by `keepsight run`), it removes the namespace ([`RunNamespace::leave`]).
pub struct Participant {
    node: std::mem::ManuallyDrop<Node<Ipc>>,
    run_id: String,
    credentials: Credentials,
    self_managed: Option<RunNamespace>,
}

impl Drop for Participant {
    fn drop(&mut self) {
        // SAFETY: the node is dropped once, here, and not used afterwards.
        unsafe { std::mem::ManuallyDrop::drop(&mut self.node) };
        if let Some(ns) = self.self_managed.take()
            && ns.leave()
        {
            tracing::debug!(run_id = ns.run_id(), "last to leave: removed the namespace");
        }
    }
}

impl Participant {
    /// Joins the namespace as node `name`, after checking the namespace's contract (same
    /// iceoryx2 version and message layouts as this build). Termination signals are noted
    /// by iceoryx2 and end [`crate::run_wait_loop`]. The run credentials come from the
    /// environment ([`Credentials::from_env`]).
    pub fn join(ns: &RunNamespace, name: &str) -> Result<Self, IpcError> {
        Self::join_with(ns, name, Credentials::from_env()?)
    }

    /// Like [`Participant::join`] with explicit credentials (the supervisor, which creates
    /// the run token, and tests).
    pub fn join_with(
        ns: &RunNamespace,
        name: &str,
        credentials: Credentials,
    ) -> Result<Self, IpcError> {
        ns.check_contract()?;
        let node_name: NodeName = name
            .try_into()
            .map_err(|e| IpcError::port("node", "name node", e))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(ns.config())
            .create::<Ipc>()
            .map_err(|e| IpcError::port("node", "create node", e))?;
        Ok(Participant {
            node: std::mem::ManuallyDrop::new(node),
            run_id: ns.run_id().to_owned(),
            credentials,
            self_managed: ns.is_self_managed().then(|| ns.clone()),
        })
    }

    /// The credentials this participant stamps and expects.
    pub fn credentials(&self) -> Credentials {
        self.credentials
    }

    /// The underlying iceoryx2 node.
    pub fn node(&self) -> &Node<Ipc> {
        &self.node
    }

    /// Removes stale resources of dead nodes (e.g. a killed predecessor of this process).
    pub fn cleanup_dead_nodes(&self) -> u64 {
        self.node.try_cleanup_dead_nodes().cleanups
    }

    fn event(&self, topic: &str, qos: &TopicQos) -> Result<EventPorts, IpcError> {
        use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
        let name = service_name(topic)?;
        let open = || {
            self.node
                .service_builder(&name)
                .event()
                .max_notifiers(qos.max_publishers + 2)
                .max_listeners(qos.max_subscribers + 2)
                .max_nodes(qos.max_nodes)
                .event_id_max_value(MAX_EVENT_ID)
                .notifier_dead_event(PUBLISHER_DEAD_EVENT)
                .open_or_create()
        };
        let svc = retry_transient(topic, open, |e| {
            matches!(
                e,
                EventOpenOrCreateError::EventOpenError(
                    EventOpenError::IsMarkedForDestruction
                        | EventOpenError::ServiceInCorruptedState
                        | EventOpenError::DoesNotExist
                        | EventOpenError::HangsInCreation,
                ) | EventOpenOrCreateError::SystemInFlux
            )
        })
        .map_err(|e| IpcError::port(topic, "open event service", e))?;
        Ok(EventPorts { svc })
    }

    /// A listener on `topic`'s event service, woken whenever any publisher of the topic
    /// sends: for a process that moves the topic's samples elsewhere without subscribing
    /// them itself (the link service). `qos` must be the topic's own.
    pub fn topic_listener(&self, topic: &str, qos: &TopicQos) -> Result<TopicListener, IpcError> {
        Ok(TopicListener {
            topic: topic.to_owned(),
            listener: self.event(topic, qos)?.listener(topic)?,
        })
    }

    /// A notifier on `topic`'s event service (sends [`DATA_EVENT`]), for waking the
    /// topic's [`TopicListener`]s without a sample.
    pub fn topic_notifier(&self, topic: &str, qos: &TopicQos) -> Result<Notifier<Ipc>, IpcError> {
        self.event(topic, qos)?.notifier(topic)
    }

    /// A publisher of `T` on `topic`, with its notifier.
    pub fn publisher<T: Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: Topic<T>,
    ) -> Result<Publisher<T>, IpcError> {
        let qos = topic.qos();
        let svc = open_typed::<T>(&self.node, topic.name(), &qos)?;
        let publisher = self.retry_publisher(topic.name(), topic.policy(), || {
            svc.publisher_builder()
                .max_loaned_samples(qos.publisher_loans)
                .create()
        })?;
        let notifier = self.event(topic.name(), &qos)?.notifier(topic.name())?;
        Ok(Publisher {
            topic: topic.name().to_owned(),
            origin: self.credentials.origin(),
            publisher,
            notifier,
            _svc: svc,
        })
    }

    /// A subscriber of `T` on `topic`, with its listener.
    pub fn subscriber<T: Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: Topic<T>,
    ) -> Result<Subscriber<T>, IpcError> {
        self.typed_subscriber(topic, true)
    }

    /// A subscriber of `T` on `topic` without a listener, for a process that drains it on its
    /// own schedule (the supervisor's recorder every few milliseconds, the estimator's
    /// commands at each frame). The topic's publishers do not wake it: every listener is one
    /// more notification per sample, so an observer that needs no wake-up should not have
    /// one. It cannot be an input of [`crate::run_wait_loop`].
    pub fn polled_subscriber<T: Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: Topic<T>,
    ) -> Result<Subscriber<T>, IpcError> {
        self.typed_subscriber(topic, false)
    }

    fn typed_subscriber<T: Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: Topic<T>,
        with_listener: bool,
    ) -> Result<Subscriber<T>, IpcError> {
        let qos = topic.qos();
        let name = topic.name();
        let svc = open_typed::<T>(&self.node, name, &qos)?;
        let subscriber = svc
            .subscriber_builder()
            .create()
            .map_err(|e| IpcError::port(name, "create subscriber", e))?;
        let listener = if with_listener {
            Some(self.event(name, &qos)?.listener(name)?)
        } else {
            None
        };
        Ok(Subscriber {
            topic: name.to_owned(),
            subscriber,
            listener,
            svc,
            admission: Admission::new(self.credentials.token),
        })
    }

    /// A publisher of `[u8]` frames with a [`FrameHeader`] on `topic` (e.g.
    /// [`keepsight_msgs::topics::CAMERA_FRAME`], or a node's own frame topic with its own
    /// sizing), for frames of up to `max_frame_bytes`.
    pub fn frame_publisher(
        &self,
        topic: Topic<[u8]>,
        max_frame_bytes: usize,
    ) -> Result<FramePublisher, IpcError> {
        let qos = topic.qos();
        let name = topic.name();
        let svc = open_frames(&self.node, name, &qos)?;
        let publisher = self.retry_publisher(name, topic.policy(), || {
            svc.publisher_builder()
                .initial_max_slice_len(max_frame_bytes)
                .allocation_strategy(AllocationStrategy::Static)
                .max_loaned_samples(qos.publisher_loans)
                .create()
        })?;
        let notifier = self.event(name, &qos)?.notifier(name)?;
        Ok(FramePublisher {
            topic: name.to_owned(),
            origin: self.credentials.origin(),
            max_frame_bytes,
            publisher,
            notifier,
            _svc: svc,
        })
    }

    /// A subscriber of `[u8]` frames with a [`FrameHeader`] on `topic` (latest frame only
    /// for [`keepsight_msgs::topics::CAMERA_FRAME`]).
    pub fn frame_subscriber(&self, topic: Topic<[u8]>) -> Result<FrameSubscriber, IpcError> {
        let qos = topic.qos();
        let name = topic.name();
        let svc = open_frames(&self.node, name, &qos)?;
        let subscriber = svc
            .subscriber_builder()
            .create()
            .map_err(|e| IpcError::port(name, "create subscriber", e))?;
        let listener = self.event(name, &qos)?.listener(name)?;
        Ok(FrameSubscriber {
            topic: name.to_owned(),
            subscriber,
            listener,
            admission: Admission::new(self.credentials.token),
        })
    }

    /// Creates a publisher; when the topic's publisher slots are taken, removes dead nodes'
    /// stale ports and retries for up to 500 ms before reporting a second publisher.
    fn retry_publisher<P>(
        &self,
        topic: &str,
        policy: PublisherPolicy,
        create: impl Fn() -> Result<P, PublisherCreateError>,
    ) -> Result<P, IpcError> {
        let deadline = std::time::Instant::now() + Duration::from_millis(500);
        loop {
            match create() {
                Ok(p) => return Ok(p),
                Err(PublisherCreateError::ExceedsMaxSupportedPublishers) => {
                    self.node
                        .blocking_cleanup_dead_nodes(Duration::from_millis(20));
                    if std::time::Instant::now() >= deadline {
                        return Err(if policy == PublisherPolicy::Single {
                            IpcError::SecondPublisher {
                                topic: topic.to_owned(),
                                run_id: self.run_id.clone(),
                            }
                        } else {
                            IpcError::port(
                                topic,
                                "create publisher",
                                "all publisher slots are taken by live processes",
                            )
                        });
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
                Err(e) => return Err(IpcError::port(topic, "create publisher", e)),
            }
        }
    }
}

fn service_name(topic: &str) -> Result<ServiceName, IpcError> {
    topic
        .try_into()
        .map_err(|e| IpcError::port(topic, "name service", e))
}

type TypedFactory<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, SampleOrigin>;
type FrameFactory =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, [u8], FrameUserHeader>;

/// Applies a [`TopicQos`] to a publish-subscribe service builder.
macro_rules! with_qos {
    ($builder:expr, $qos:expr) => {
        $builder
            .max_publishers($qos.max_publishers)
            .max_subscribers($qos.max_subscribers)
            .subscriber_max_buffer_size($qos.subscriber_buffer)
            .subscriber_max_borrowed_samples($qos.subscriber_borrowed)
            .history_size($qos.history)
            .max_nodes($qos.max_nodes)
            .enable_safe_overflow(true)
    };
}

fn map_open_error(
    topic: &str,
    expected: String,
    size_bytes: usize,
    e: PublishSubscribeOpenOrCreateError,
) -> IpcError {
    match e {
        PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
            PublishSubscribeOpenError::IncompatibleTypes,
        ) => IpcError::TypeMismatch {
            topic: topic.to_owned(),
            expected,
            size_bytes,
        },
        other => IpcError::port(topic, "open service", other),
    }
}

/// Opens or creates a pub-sub service, retrying the transient states iceoryx2 reports while
/// another process creates or removes the same service.
fn open_retrying<F>(
    topic: &str,
    open: impl FnMut() -> Result<F, PublishSubscribeOpenOrCreateError>,
) -> Result<F, PublishSubscribeOpenOrCreateError> {
    retry_transient(topic, open, |e| {
        matches!(
            e,
            PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                PublishSubscribeOpenError::IsMarkedForDestruction
                    | PublishSubscribeOpenError::ServiceInCorruptedState
                    | PublishSubscribeOpenError::DoesNotExist,
            ) | PublishSubscribeOpenOrCreateError::SystemInFlux
        )
    })
}

/// Calls `open` until it succeeds, fails for good, or 50 transient failures (10 ms apart)
/// have passed; `transient` says which errors mean "another process is creating or removing
/// the same service right now" (services start concurrently).
fn retry_transient<F, E>(
    topic: &str,
    mut open: impl FnMut() -> Result<F, E>,
    transient: impl Fn(&E) -> bool,
) -> Result<F, E> {
    let mut attempts = 0;
    loop {
        match open() {
            Err(e) if attempts < 50 && transient(&e) => {
                attempts += 1;
                tracing::debug!(topic, attempts, "service in transition, retrying");
                std::thread::sleep(Duration::from_millis(10));
            }
            other => return other,
        }
    }
}

fn open_typed<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    topic: &str,
    qos: &TopicQos,
) -> Result<TypedFactory<T>, IpcError> {
    let name = service_name(topic)?;
    open_retrying(topic, || {
        with_qos!(
            node.service_builder(&name)
                .publish_subscribe::<T>()
                .user_header::<SampleOrigin>(),
            qos
        )
        .open_or_create()
    })
    .map_err(|e| {
        // SAFETY: reads the compile-time type name.
        let expected = format!(
            "{} with user header {}",
            unsafe { <T as ZeroCopySend>::type_name() },
            unsafe { <SampleOrigin as ZeroCopySend>::type_name() }
        );
        map_open_error(topic, expected, core::mem::size_of::<T>(), e)
    })
}

fn open_frames(node: &Node<Ipc>, topic: &str, qos: &TopicQos) -> Result<FrameFactory, IpcError> {
    let name = service_name(topic)?;
    open_retrying(topic, || {
        with_qos!(
            node.service_builder(&name)
                .publish_subscribe::<[u8]>()
                .user_header::<FrameUserHeader>(),
            qos
        )
        .open_or_create()
    })
    .map_err(|e| {
        // SAFETY: reads the compile-time type name.
        let header = unsafe { <FrameUserHeader as ZeroCopySend>::type_name() };
        map_open_error(
            topic,
            format!("[u8] with user header {header}"),
            core::mem::size_of::<FrameUserHeader>(),
            e,
        )
    })
}

struct EventPorts {
    svc: iceoryx2::service::port_factory::event::PortFactory<Ipc>,
}

impl EventPorts {
    fn notifier(&self, topic: &str) -> Result<Notifier<Ipc>, IpcError> {
        self.svc
            .notifier_builder()
            .default_event_id(DATA_EVENT)
            .create()
            .map_err(|e| IpcError::port(topic, "create notifier", e))
    }

    fn listener(&self, topic: &str) -> Result<Listener<Ipc>, IpcError> {
        self.svc
            .listener_builder()
            .create()
            .map_err(|e| IpcError::port(topic, "create listener", e))
    }
}

/// Sends [`REHEARSAL_EVENT`] on `topic`'s notifier.
fn announce(notifier: &Notifier<Ipc>, topic: &str) -> Result<(), IpcError> {
    notifier
        .notify_with_custom_event_id(REHEARSAL_EVENT)
        .map(drop)
        .map_err(|e| IpcError::port(topic, "announce", e))
}

/// Publishes `T` samples and wakes the topic's subscribers.
pub struct Publisher<T: Debug + ZeroCopySend + 'static> {
    topic: String,
    origin: SampleOrigin,
    publisher: iceoryx2::port::publisher::Publisher<Ipc, T, SampleOrigin>,
    notifier: Notifier<Ipc>,
    _svc: TypedFactory<T>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Publisher<T> {
    /// Writes `msg` into shared memory, delivers it and notifies the listeners; returns the
    /// number of subscribers reached.
    pub fn send(&self, msg: T) -> Result<usize, IpcError> {
        let delivered = self.send_quiet(msg)?;
        self.notifier
            .notify()
            .map_err(|e| IpcError::port(&self.topic, "notify", e))?;
        Ok(delivered)
    }

    /// Delivers `msg` without waking the listeners (they see it at their next wake-up); for
    /// high-rate topics whose consumers only need batches, e.g. `plant/state` at 1 kHz.
    pub fn send_quiet(&self, msg: T) -> Result<usize, IpcError> {
        let mut sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| IpcError::port(&self.topic, "loan", e))?;
        *sample.user_header_mut() = self.origin;
        sample
            .write_payload(msg)
            .send()
            .map_err(|e| IpcError::port(&self.topic, "send", e))
    }

    /// Loans a sample and returns it unsent: runs the loan path of [`Publisher::send`]
    /// without delivering anything (part of a rehearsal, [`crate::Wake::Rehearse`]).
    pub fn rehearse_loan(&self) -> Result<(), IpcError> {
        self.publisher
            .loan_uninit()
            .map(drop)
            .map_err(|e| IpcError::port(&self.topic, "loan", e))
    }

    /// Tells the listeners that a sample is due soon ([`REHEARSAL_EVENT`]); nothing is sent.
    pub fn announce(&self) -> Result<(), IpcError> {
        announce(&self.notifier, &self.topic)
    }

    /// Wakes the listeners without sending (after a batch of [`Publisher::send_quiet`]).
    pub fn notify(&self) -> Result<(), IpcError> {
        self.notifier
            .notify()
            .map(|_| ())
            .map_err(|e| IpcError::port(&self.topic, "notify", e))
    }

    /// The topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

/// Receives `T` samples; blocks through its listener in [`crate::run_wait_loop`] (or, made
/// by [`Participant::polled_subscriber`], has none and is drained when its owner decides).
pub struct Subscriber<T: Debug + ZeroCopySend + 'static> {
    topic: String,
    subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, T, SampleOrigin>,
    listener: Option<Listener<Ipc>>,
    svc: TypedFactory<T>,
    admission: Admission,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Subscriber<T> {
    /// Hands every queued sample of the run's own services to `f` in arrival order; returns
    /// how many there were. Samples without the run's token are dropped and counted
    /// ([`Subscriber::rejected`]).
    pub fn drain(&self, mut f: impl FnMut(&T)) -> Result<usize, IpcError> {
        self.drain_with_origin(|m, _| f(m))
    }

    /// Like [`Subscriber::drain`], also handing over each sample's [`SampleOrigin`] (which
    /// incarnation of its service published it).
    pub fn drain_with_origin(
        &self,
        mut f: impl FnMut(&T, &SampleOrigin),
    ) -> Result<usize, IpcError> {
        let mut n = 0;
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| IpcError::port(&self.topic, "receive", e))?
        {
            if self.admission.admit(&self.topic, sample.user_header()) {
                f(sample.payload(), sample.user_header());
                n += 1;
            }
        }
        Ok(n)
    }

    /// Samples dropped so far because they did not carry the run's token.
    pub fn rejected(&self) -> u64 {
        self.admission.rejected()
    }

    /// Drains the queue and returns the newest sample, if any arrived.
    pub fn latest(&self) -> Result<Option<T>, IpcError> {
        let mut last = None;
        self.drain(|m| last = Some(*m))?;
        Ok(last)
    }

    /// Number of publishers currently connected to the topic.
    pub fn publisher_count(&self) -> usize {
        self.svc.dynamic_config().number_of_publishers()
    }

    /// The topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

/// Publishes camera frames written in place into shared memory.
pub struct FramePublisher {
    topic: String,
    origin: SampleOrigin,
    max_frame_bytes: usize,
    publisher: iceoryx2::port::publisher::Publisher<Ipc, [u8], FrameUserHeader>,
    notifier: Notifier<Ipc>,
    _svc: FrameFactory,
}

/// A frame being written in shared memory; [`FrameLoan::send`] publishes it.
pub struct FrameLoan<'a> {
    sample: SampleMut<Ipc, [u8], FrameUserHeader>,
    owner: &'a FramePublisher,
}

impl FramePublisher {
    /// Tells the listeners that a frame is due soon ([`REHEARSAL_EVENT`]); nothing is sent.
    pub fn announce(&self) -> Result<(), IpcError> {
        announce(&self.notifier, &self.topic)
    }

    /// Loans a `len`-byte frame in shared memory with every byte set to `fill` (e.g. the
    /// background level), for the caller to render or capture into.
    pub fn loan(&self, len: usize, fill: u8) -> Result<FrameLoan<'_>, IpcError> {
        self.loan_chunk(len, Some(fill))
    }

    /// Loans a `len`-byte frame without setting its bytes, for a caller that overwrites every
    /// one of them (a camera source writes every pixel): the bytes are whatever the chunk held
    /// before (an earlier frame, or the zeros of fresh shared memory), and not clearing them
    /// saves a pass over the frame (300 KB at 640x480).
    pub fn loan_for_overwrite(&self, len: usize) -> Result<FrameLoan<'_>, IpcError> {
        self.loan_chunk(len, None)
    }

    fn loan_chunk(&self, len: usize, fill: Option<u8>) -> Result<FrameLoan<'_>, IpcError> {
        if len > self.max_frame_bytes {
            return Err(IpcError::FrameTooLarge {
                topic: self.topic.clone(),
                requested_bytes: len,
                max_bytes: self.max_frame_bytes,
            });
        }
        let mut uninit = self
            .publisher
            .loan_slice_uninit(len)
            .map_err(|e| IpcError::port(&self.topic, "loan", e))?;
        let payload = uninit.payload_mut();
        if let Some(fill) = fill {
            // SAFETY: `payload` is `len` writable bytes.
            unsafe { core::ptr::write_bytes(payload.as_mut_ptr(), fill, payload.len()) };
        }
        // SAFETY: the payload is shared memory the kernel zero-filled when the segment was
        // created (ftruncate + mmap), and only ever written with bytes since: every byte is
        // an initialized u8 whether or not it was just filled.
        let mut sample = unsafe { uninit.assume_init() };
        *sample.user_header_mut() = FrameUserHeader {
            origin: self.origin,
            frame: FrameHeader::default(),
        };
        Ok(FrameLoan {
            sample,
            owner: self,
        })
    }

    /// The topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Largest frame this publisher can send, bytes.
    pub fn max_frame_bytes(&self) -> usize {
        self.max_frame_bytes
    }
}

impl FrameLoan<'_> {
    /// The frame's pixels in shared memory.
    pub fn pixels_mut(&mut self) -> &mut [u8] {
        self.sample.payload_mut()
    }

    /// The frame's header.
    pub fn header_mut(&mut self) -> &mut FrameHeader {
        &mut self.sample.user_header_mut().frame
    }

    /// Publishes the frame without waking the listeners: for consumers that poll their
    /// subscriber instead of waiting on its listener (a busy-polling or fixed-rate loop, e.g.
    /// the benchmark's busy-polling mode), which saves the notification's system call per
    /// frame. Returns the subscribers reached.
    pub fn send_quiet(self) -> Result<usize, IpcError> {
        self.sample
            .send()
            .map_err(|e| IpcError::port(&self.owner.topic, "send", e))
    }

    /// Publishes the frame and notifies the listeners; returns the subscribers reached.
    pub fn send(self) -> Result<usize, IpcError> {
        let topic = &self.owner.topic;
        let delivered = self
            .sample
            .send()
            .map_err(|e| IpcError::port(topic, "send", e))?;
        self.owner
            .notifier
            .notify()
            .map_err(|e| IpcError::port(topic, "notify", e))?;
        Ok(delivered)
    }
}

/// Receives camera frames (latest only) without copying them.
pub struct FrameSubscriber {
    topic: String,
    subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, [u8], FrameUserHeader>,
    listener: Listener<Ipc>,
    admission: Admission,
}

/// A received frame, still in shared memory; dropping it returns the memory.
pub struct Frame {
    sample: Sample<Ipc, [u8], FrameUserHeader>,
}

impl Frame {
    /// The frame header.
    pub fn header(&self) -> &FrameHeader {
        &self.sample.user_header().frame
    }

    /// Who published the frame.
    pub fn origin(&self) -> &SampleOrigin {
        &self.sample.user_header().origin
    }

    /// The pixels.
    pub fn pixels(&self) -> &[u8] {
        self.sample.payload()
    }
}

impl FrameSubscriber {
    /// The next queued frame of the run's own camera, if any (frames without the run's
    /// token are dropped and counted on the way).
    fn next_admitted(&self) -> Result<Option<Frame>, IpcError> {
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| IpcError::port(&self.topic, "receive", e))?
        {
            if self
                .admission
                .admit(&self.topic, &sample.user_header().origin)
            {
                return Ok(Some(Frame { sample }));
            }
        }
        Ok(None)
    }

    /// The newest queued frame of the run's own camera, if any (older ones are released;
    /// frames without the run's token are dropped and counted).
    pub fn latest(&self) -> Result<Option<Frame>, IpcError> {
        let mut last = None;
        while let Some(frame) = self.next_admitted()? {
            last = Some(frame);
        }
        Ok(last)
    }

    /// Calls `f` with every queued frame of the run, oldest first (a recorder that must see
    /// every frame, not only the newest); returns how many.
    pub fn drain(&self, mut f: impl FnMut(&Frame)) -> Result<usize, IpcError> {
        let mut n = 0;
        while let Some(frame) = self.next_admitted()? {
            f(&frame);
            n += 1;
        }
        Ok(n)
    }

    /// Frames dropped so far because they did not carry the run's token.
    pub fn rejected(&self) -> u64 {
        self.admission.rejected()
    }

    /// The topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

/// Something the wait loop can block on: a port with a listener.
pub trait Wakeable {
    /// The listener woken by the topic's publishers (`None` for a polled subscriber).
    fn listener(&self) -> Option<&Listener<Ipc>>;
    /// The topic name (for logs and errors).
    fn topic_name(&self) -> &str;
}

impl<T: Debug + ZeroCopySend + 'static> Wakeable for Subscriber<T> {
    fn listener(&self) -> Option<&Listener<Ipc>> {
        self.listener.as_ref()
    }
    fn topic_name(&self) -> &str {
        &self.topic
    }
}

impl Wakeable for FrameSubscriber {
    fn listener(&self) -> Option<&Listener<Ipc>> {
        Some(&self.listener)
    }
    fn topic_name(&self) -> &str {
        &self.topic
    }
}

/// A listener on a topic's event service alone (see [`Participant::topic_listener`]); an
/// input of [`crate::run_wait_loop`].
pub struct TopicListener {
    topic: String,
    listener: Listener<Ipc>,
}

impl Wakeable for TopicListener {
    fn listener(&self) -> Option<&Listener<Ipc>> {
        Some(&self.listener)
    }
    fn topic_name(&self) -> &str {
        &self.topic
    }
}

/// `ns`'s iceoryx2 configuration with its service defaults set to `qos` and keepsight's
/// event settings: a service another process creates with the defaults (iceoryx2's link,
/// mirroring a topic of another host) then opens for keepsight's own ports of that topic.
pub fn mirror_config(ns: &RunNamespace, qos: &TopicQos) -> Config {
    let mut config = ns.config().clone();
    let ps = &mut config.defaults.publish_subscribe;
    ps.max_publishers = qos.max_publishers;
    ps.max_subscribers = qos.max_subscribers;
    ps.max_nodes = qos.max_nodes;
    ps.subscriber_max_buffer_size = qos.subscriber_buffer;
    ps.subscriber_max_borrowed_samples = qos.subscriber_borrowed;
    ps.publisher_history_size = qos.history;
    ps.publisher_max_loaned_samples = qos.publisher_loans.max(ps.publisher_max_loaned_samples);
    ps.enable_safe_overflow = true;
    let ev = &mut config.defaults.event;
    ev.max_notifiers = qos.max_publishers + 2;
    ev.max_listeners = qos.max_subscribers + 2;
    ev.max_nodes = qos.max_nodes;
    ev.event_id_max_value = MAX_EVENT_ID;
    ev.notifier_dead_event = Some(PUBLISHER_DEAD_EVENT.as_value());
    config
}

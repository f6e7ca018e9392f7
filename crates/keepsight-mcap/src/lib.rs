//! keepsight's MCAP recording, viewable in Foxglove with no plugin.
//!
//! - [`Channel`]: the channel set (topic, Foxglove well-known schema or JSON Schema, message
//!   encoding), shared by every transport that shows a run.
//! - [`raw`] and [`scene`]: encoders from keepsight messages and config to channel messages
//!   (and the raw JSON back to messages, bit-exact).
//! - [`RecordingWriter`]: chunked, compressed, a chunk at least every second.
//! - [`Capture`]: records a live run from its own iceoryx2 node, with bounded memory.
//! - [`RecordingFile`]: reads a recording back (replay, tests), streamed with bounded memory
//!   ([`stream`]), naming what is wrong and where.

pub mod capture;
pub mod channels;
pub mod encoder;
pub mod jpeg;
pub mod logs;
pub mod raw;
pub mod reader;
pub mod scene;
pub mod stream;
pub mod take;
pub mod writer;

pub use capture::{Capture, CaptureRequest, CaptureSummary, EventSink};
pub use channels::{Channel, ChannelSpec, encode_foxglove};
pub use logs::{EventLayer, EventTap};
pub use reader::{Item, ReadError, RecordedChannel, RecordedMessage, RecordingFile, Walked};
pub use take::FrameLoss;
pub use writer::{ChannelStats, RecordingWriter, WriteError};

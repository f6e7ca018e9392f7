//! keepsight camera library: the synthetic LED renderer, the live cameras (a V4L2 device or a
//! GStreamer pipeline, sharing one capture loop), the video-file frame source (all through
//! OpenCV) and the lossless recorder. The service binary only wires
//! these to iceoryx2; everything here is testable without IPC.
//!
//! Every source writes Gray8 frames into a caller-provided `&mut [u8]` with a row stride
//! (the wiring passes the loaned shared-memory slice), and returns the [`FrameHeader`] for it.
//!
//! [`FrameHeader`]: keepsight_msgs::FrameHeader

pub mod device;
pub mod error;
pub mod file;
pub mod gstreamer;
pub mod image;
pub mod live;
pub mod noise;
pub mod record;
pub mod service;
pub mod source;
pub mod spot;
pub mod synthetic;
pub mod truth;

pub use device::open_device;
pub use error::CameraError;
pub use file::FileSource;
pub use gstreamer::open_gstreamer;
pub use live::LiveSource;
pub use record::{
    FrameRecorder, RecordingFormat, RecordingInfo, record_synthetic, requests_for_trajectory,
};
pub use source::{FilePlayer, FrameInput, FrameSource, FrameTrigger, open_frame_source};
pub use synthetic::{FrameRequest, RenderedFrame, RobotMotion, SyntheticCamera};

//! keepsight camera library: the synthetic LED renderer, the V4L2 device and video-file frame
//! sources (all through OpenCV) and the lossless recorder. The service binary only wires
//! these to iceoryx2; everything here is testable without IPC.
//!
//! Every source writes Gray8 frames into a caller-provided `&mut [u8]` with a row stride
//! (the wiring passes the loaned shared-memory slice), and returns the [`FrameHeader`] for it.
//!
//! [`FrameHeader`]: keepsight_msgs::FrameHeader

pub mod device;
pub mod error;
pub mod file;
pub mod image;
pub mod noise;
pub mod record;
pub mod service;
pub mod source;
pub mod spot;
pub mod synthetic;
pub mod truth;

pub use device::DeviceSource;
pub use error::CameraError;
pub use file::FileSource;
pub use record::{
    FrameRecorder, RecordingFormat, RecordingInfo, record_synthetic, requests_for_trajectory,
};
pub use source::{FilePlayer, FrameInput, FrameSource, FrameTrigger, open_frame_source};
pub use synthetic::{FrameRequest, RenderedFrame, RobotMotion, SyntheticCamera};

//! From keepsight messages to the recording's channel messages: what each sample becomes
//! (raw JSON, images, poses, transforms), with which log time, plus the recording's header
//! (metadata, config attachment) and end record.

use crate::capture::CaptureRequest;
use crate::channels::{Channel, encode_foxglove};
use crate::take::{FrameCounters, FrameLoss};
use crate::writer::{ChannelSink, RecordingWriter, WriteError};
use crate::{raw, scene};
use foxglove::messages::log::Level;
use keepsight_config::{Config, FrameStorage};
use keepsight_msgs::{ControlStatus, FrameHeader, PlantState, PoseEstimate, VelocityCommand};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::Ordering;

/// Metadata record with the recording's identity.
pub const META_RECORDING: &str = "keepsight";
/// Metadata record with the resolved config (`toml`).
pub const META_CONFIG: &str = "keepsight.config";
/// Metadata record written last, when the recording finished.
pub const META_END: &str = "keepsight.end";

/// One thing to record.
#[derive(Debug)]
pub enum Item {
    /// A camera frame, copied out of shared memory.
    Frame {
        /// Its header.
        header: FrameHeader,
        /// Its pixels.
        pixels: Vec<u8>,
    },
    /// A `vision/pose` sample.
    Pose(PoseEstimate),
    /// A `control/command` sample.
    Command(VelocityCommand),
    /// A `plant/state` sample.
    State(PlantState),
    /// A `control/status` sample.
    Status(ControlStatus),
    /// A log record for `/events` or `/log`.
    Log {
        /// `Channel::Events` or `Channel::Log`.
        channel: Channel,
        /// Level.
        level: Level,
        /// Who logged it.
        name: String,
        /// The text.
        message: String,
    },
    /// The run is over: write the end record and finish the file.
    Finish {
        /// Frames the recording lacks.
        loss: FrameLoss,
    },
}

/// Writes the metadata (identity, resolved config) and attaches the config file.
pub fn write_header(w: &mut RecordingWriter, r: &CaptureRequest) -> Result<(), WriteError> {
    let c = &r.config;
    let mut meta = BTreeMap::new();
    meta.insert("version".into(), env!("CARGO_PKG_VERSION").into());
    meta.insert("run_id".into(), r.run_id.clone());
    meta.insert(
        "timing".into(),
        format!("{:?}", c.scenario.timing).to_lowercase(),
    );
    meta.insert("frames".into(), c.record.frames.name().into());
    meta.insert("frame_every_n".into(), c.record.frame_every_n.to_string());
    meta.insert("config_file".into(), r.config_path.display().to_string());
    meta.insert("overrides".into(), r.overrides.join("\n"));
    for schema in [
        raw::RawSchema::frame_header(),
        raw::RawSchema::pose(),
        raw::RawSchema::command(),
        raw::RawSchema::state(),
        raw::RawSchema::status(),
    ] {
        meta.insert(format!("type.{}", schema.type_name), "json".into());
    }
    w.metadata(META_RECORDING, meta)?;
    let mut config = BTreeMap::new();
    config.insert("toml".into(), c.to_toml());
    w.metadata(META_CONFIG, config)?;
    if let Ok(bytes) = std::fs::read(&r.config_path) {
        let name = r
            .config_path
            .file_name()
            .map_or("config.toml".into(), |n| n.to_string_lossy().into_owned());
        w.attach(&name, "application/toml", 0, &bytes)?;
    }
    Ok(())
}

/// Turns items into channel messages.
pub struct Encoder {
    config: Config,
    /// Latest scenario time seen (capture and plant times), ns: the log time of what has
    /// no time of its own (log records).
    now_ns: u64,
    statics_written: bool,
    last_phi_rad: f64,
    counters: Arc<FrameCounters>,
}

impl Encoder {
    /// An encoder for a run with `config`; `counters.queued` counts frames in the queue.
    pub fn new(config: &Config, counters: Arc<FrameCounters>) -> Self {
        Encoder {
            config: config.clone(),
            now_ns: 0,
            statics_written: false,
            last_phi_rad: 0.0,
            counters,
        }
    }

    fn advance(&mut self, w: &mut impl ChannelSink, t_ns: u64) -> Result<(), WriteError> {
        if t_ns != u64::MAX {
            self.now_ns = self.now_ns.max(t_ns);
        }
        if !self.statics_written && self.now_ns > 0 {
            // The static channels at the first time of the run, so the timeline starts there.
            self.statics_written = true;
            let t = self.now_ns;
            w.write(
                Channel::Scene,
                t,
                t,
                &encode_foxglove(&scene::scene(t, &self.config)),
            )?;
            w.write(
                Channel::Calibration,
                t,
                t,
                &encode_foxglove(&scene::calibration(t, &self.config)),
            )?;
            w.write(
                Channel::Transforms,
                t,
                t,
                &encode_foxglove(&scene::camera_mount(t)),
            )?;
        }
        Ok(())
    }

    fn json(
        w: &mut impl ChannelSink,
        c: Channel,
        t: u64,
        p: u64,
        v: &serde_json::Value,
    ) -> Result<(), WriteError> {
        w.write(c, t, p, v.to_string().as_bytes())
    }

    /// Writes one item (to the recording, or to a live view: any [`ChannelSink`]).
    pub fn write(&mut self, w: &mut impl ChannelSink, item: Item) -> Result<(), WriteError> {
        match item {
            Item::Frame { header: h, pixels } => {
                self.counters.queued.fetch_sub(1, Ordering::AcqRel);
                let t = h.capture_time_ns;
                self.advance(w, t)?;
                Self::json(
                    w,
                    Channel::RawFrame,
                    t,
                    h.publish_time_ns,
                    &raw::frame_header_json(&h),
                )?;
                match self.config.record.frames {
                    FrameStorage::Lossless => w.write(
                        Channel::Image,
                        t,
                        h.publish_time_ns,
                        &encode_foxglove(&scene::raw_image(&h, &pixels)),
                    )?,
                    FrameStorage::Jpeg => {
                        match crate::jpeg::encode(&h, &pixels, self.config.record.jpeg_quality) {
                            Ok(jpeg) => w.write(
                                Channel::CompressedImage,
                                t,
                                h.publish_time_ns,
                                &encode_foxglove(&scene::jpeg_image(&h, jpeg)),
                            )?,
                            Err(e) => {
                                tracing::warn!(frame = h.seq, error = %e, "frame not recorded")
                            }
                        }
                    }
                }
                if h.truth_valid {
                    w.write(
                        Channel::PoseTrue,
                        t,
                        h.publish_time_ns,
                        &encode_foxglove(&scene::pose_in_world(t, &h.truth)),
                    )?;
                }
            }
            Item::Pose(p) => {
                let t = p.capture_time_ns;
                self.advance(w, t)?;
                Self::json(
                    w,
                    Channel::RawPose,
                    t,
                    p.publish_time_ns,
                    &raw::pose_estimate_json(&p),
                )?;
                if p.valid {
                    self.last_phi_rad = p.phi_rad;
                    w.write(
                        Channel::PoseEstimated,
                        t,
                        p.publish_time_ns,
                        &encode_foxglove(&scene::pose_in_world(t, &p.pose)),
                    )?;
                    w.write(
                        Channel::Transforms,
                        t,
                        p.publish_time_ns,
                        &encode_foxglove(&scene::robot_transform(
                            t,
                            scene::ROBOT_ESTIMATED,
                            &p.pose,
                        )),
                    )?;
                }
            }
            Item::Command(c) => {
                let t = match c.source_capture_time_ns {
                    0 | u64::MAX => self.now_ns,
                    t => t,
                };
                self.advance(w, t)?;
                Self::json(
                    w,
                    Channel::RawCommand,
                    t,
                    c.publish_time_ns,
                    &raw::command_json(&c),
                )?;
            }
            Item::State(s) => {
                let t = s.time_ns;
                self.advance(w, t)?;
                Self::json(w, Channel::RawState, t, t, &raw::state_json(&s))?;
                w.write(
                    Channel::PosePlant,
                    t,
                    t,
                    &encode_foxglove(&scene::pose_in_world(t, &s.pose)),
                )?;
                w.write(
                    Channel::Transforms,
                    t,
                    t,
                    &encode_foxglove(&scene::robot_transform(t, scene::ROBOT, &s.pose)),
                )?;
            }
            Item::Status(s) => {
                let t = s.time_ns;
                self.advance(w, t)?;
                Self::json(
                    w,
                    Channel::RawStatus,
                    t,
                    t,
                    &raw::status_json(&s, self.last_phi_rad),
                )?;
            }
            Item::Log {
                channel,
                level,
                name,
                message,
            } => {
                let t = self.now_ns;
                let log = scene::log(t, level, &name, message);
                w.write(channel, t, t, &encode_foxglove(&log))?;
            }
            Item::Finish { .. } => {}
        }
        Ok(())
    }

    /// Drops an item unwritten (the recording ended early on a write error): a frame leaves
    /// the queue's count, so a capture waiting for room in the queue is not held.
    pub fn discard(&self, item: Item) {
        if let Item::Frame { .. } = item {
            self.counters.queued.fetch_sub(1, Ordering::AcqRel);
        }
    }

    /// Writes the end record (the recording finished; frames dropped).
    pub fn write_end(
        &mut self,
        w: &mut RecordingWriter,
        loss: FrameLoss,
    ) -> Result<(), WriteError> {
        let mut end = BTreeMap::new();
        end.insert("finished".into(), "true".into());
        end.insert("frames_dropped".into(), loss.dropped.to_string());
        end.insert("frames_missing".into(), loss.missing.to_string());
        w.metadata(META_END, end)
    }
}

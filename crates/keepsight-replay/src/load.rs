//! What a replay needs from a recording, checked in one streamed pass before any service
//! starts: the config it ran with, how its frames were stored, the channels replay reads
//! (with the message versions this build reads), every frame header against its image, and
//! the recorded poses and commands by frame. Every problem is bad input (exit 2) naming the
//! file and, for damage, the record and its offset.

use crate::frames::FramePairer;
use keepsight_mcap::encoder::{META_CONFIG, META_RECORDING};
use keepsight_mcap::{Channel, Item, RecordedChannel, RecordingFile, raw};
use keepsight_msgs::{PoseEstimate, VelocityCommand};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The recording, read and checked.
pub struct Recorded {
    /// The file (its frames are streamed from it again during the replay).
    pub file: RecordingFile,
    /// The resolved config of the recorded run (TOML).
    pub config_toml: String,
    /// `lockstep` or `realtime`.
    pub timing: String,
    /// `lossless` or `jpeg`.
    pub frames: String,
    /// Every Nth frame was kept.
    pub frame_every_n: u32,
    /// Recorded poses by frame sequence (of recorded frames only).
    pub poses: BTreeMap<u64, PoseEstimate>,
    /// Recorded commands by source frame sequence (the first for each frame with a pose).
    pub commands: BTreeMap<u64, VelocityCommand>,
    /// Frames with an image.
    pub frame_count: usize,
}

/// The channels replay reads, with the schema and encoding it expects of each.
fn expected(channel: Channel) -> Option<(&'static str, &'static str)> {
    Some(match channel {
        Channel::RawPose => (raw::RawSchema::pose().type_name, "json"),
        Channel::RawCommand => (raw::RawSchema::command().type_name, "json"),
        Channel::RawFrame => (raw::RawSchema::frame_header().type_name, "json"),
        Channel::Image => ("foxglove.RawImage", "protobuf"),
        Channel::CompressedImage => ("foxglove.CompressedImage", "protobuf"),
        _ => return None,
    })
}

/// A channel replay reads must carry the schema and encoding this build reads.
pub fn check_channel(c: &RecordedChannel) -> Result<(), String> {
    let Some((schema, encoding)) = Channel::from_topic(&c.topic).and_then(expected) else {
        return Ok(());
    };
    if c.schema_name == schema && c.message_encoding == encoding {
        return Ok(());
    }
    if schema.starts_with("keepsight::") && c.schema_name.starts_with("keepsight::") {
        return Err(format!(
            "{}: recorded as message version {}, this build reads {schema}: replay it with the keepsight version that recorded it",
            c.topic, c.schema_name
        ));
    }
    Err(format!(
        "{}: recorded with schema `{}` in `{}`, replay reads `{schema}` in `{encoding}`",
        c.topic, c.schema_name, c.message_encoding
    ))
}

/// What one pass over the file collects.
#[derive(Default)]
struct Scan {
    identity: Option<BTreeMap<String, String>>,
    config_toml: Option<String>,
    pairer: FramePairer,
    frame_seqs: BTreeSet<u64>,
    frame_count: usize,
    poses: BTreeMap<u64, PoseEstimate>,
    commands: BTreeMap<u64, VelocityCommand>,
}

impl Scan {
    fn take(&mut self, item: Item<'_>) -> Result<(), String> {
        match item {
            Item::Metadata(m) if m.name == META_RECORDING => {
                self.identity = Some(m.metadata.clone());
            }
            Item::Metadata(m) if m.name == META_CONFIG => {
                self.config_toml = m.metadata.get("toml").cloned();
            }
            Item::Message { channel, message } => {
                check_channel(channel)?;
                self.message(channel, &message.data)?;
            }
            _ => {}
        }
        Ok(())
    }

    fn message(&mut self, channel: &RecordedChannel, data: &[u8]) -> Result<(), String> {
        let json = || -> Result<serde_json::Value, String> {
            serde_json::from_slice(data).map_err(|e| format!("not JSON: {e}"))
        };
        match Channel::from_topic(&channel.topic) {
            Some(Channel::RawPose) => {
                let p = raw::pose_estimate_from_json(&json()?).map_err(|e| e.to_string())?;
                if self.frame_seqs.contains(&p.frame_seq) {
                    self.poses.entry(p.frame_seq).or_insert(p);
                }
            }
            Some(Channel::RawCommand) => {
                let c = raw::command_from_json(&json()?).map_err(|e| e.to_string())?;
                if self.poses.contains_key(&c.source_frame_seq) {
                    self.commands.entry(c.source_frame_seq).or_insert(c);
                }
            }
            _ => {
                if let Some(frame) = self.pairer.take(channel, data, false)? {
                    self.frame_seqs.insert(frame.header.seq);
                    self.frame_count += 1;
                }
            }
        }
        Ok(())
    }
}

/// Reads and checks `path`.
pub fn load(path: &Path) -> Result<Recorded, String> {
    let file = RecordingFile::open(path).map_err(|e| e.to_string())?;
    let mut scan = Scan::default();
    let walked = file
        .for_each(|item| scan.take(item))
        .map_err(|e| e.to_string())?;
    let name = path.display();
    if !walked.finished {
        return Err(format!(
            "{name}: truncated: the file ends at offset {} with no footer (its writer did not finish it, e.g. the run was killed)",
            walked.len_bytes
        ));
    }
    let identity = scan.identity.take().ok_or_else(|| {
        format!("{name}: no `{META_RECORDING}` metadata: not a keepsight recording")
    })?;
    let config_toml = scan.config_toml.take().ok_or_else(|| {
        format!("{name}: no `{META_CONFIG}` metadata: the recorded config is missing")
    })?;
    check_replayable(path, &walked.channels, &scan)?;
    let get = |k: &str| identity.get(k).cloned().unwrap_or_default();
    Ok(Recorded {
        file,
        config_toml,
        timing: get("timing"),
        frames: get("frames"),
        frame_every_n: get("frame_every_n").parse().unwrap_or(1),
        poses: scan.poses,
        commands: scan.commands,
        frame_count: scan.frame_count,
    })
}

/// The file has the channels replay reads and at least one frame to replay.
fn check_replayable(path: &Path, channels: &[RecordedChannel], scan: &Scan) -> Result<(), String> {
    let name = path.display();
    if channels.is_empty() {
        return Err(format!(
            "{name}: no messages recorded (only metadata): nothing to replay"
        ));
    }
    let has = |c: Channel| channels.iter().any(|r| r.topic == c.topic());
    let mut missing: Vec<String> = [Channel::RawFrame, Channel::RawPose, Channel::RawCommand]
        .into_iter()
        .filter(|&c| !has(c))
        .map(|c| format!("`{}`", c.topic()))
        .collect();
    if !has(Channel::Image) && !has(Channel::CompressedImage) {
        missing.push(format!(
            "`{}` (or `{}`)",
            Channel::Image.topic(),
            Channel::CompressedImage.topic()
        ));
    }
    if !missing.is_empty() {
        let mut present: Vec<&str> = channels.iter().map(|c| c.topic.as_str()).collect();
        present.truncate(12);
        return Err(format!(
            "{name}: no messages on {}: replay needs them (the file has messages on {})",
            missing.join(", "),
            present.join(", ")
        ));
    }
    if scan.frame_count == 0 {
        return Err(format!(
            "{name}: no camera frames recorded ({} with their {} or {}): nothing to replay",
            Channel::RawFrame.topic(),
            Channel::Image.topic(),
            Channel::CompressedImage.topic()
        ));
    }
    if scan.poses.is_empty() {
        return Err(format!(
            "{name}: none of the {} recorded frames has a recorded {} after it: nothing to replay",
            scan.frame_count,
            Channel::RawPose.topic()
        ));
    }
    Ok(())
}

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
            // A pose may be written before its frame (the recorder's queues are separate).
            Some(Channel::RawPose) => {
                let p = raw::pose_estimate_from_json(&json()?).map_err(|e| e.to_string())?;
                self.poses.entry(p.frame_seq).or_insert(p);
                within_limit(self.poses.len(), "recorded poses")?;
            }
            Some(Channel::RawCommand) => {
                let c = raw::command_from_json(&json()?).map_err(|e| e.to_string())?;
                self.commands.entry(c.source_frame_seq).or_insert(c);
                within_limit(self.commands.len(), "recorded commands")?;
            }
            _ => {
                if let Some(frame) = self.pairer.take(channel, data, false)? {
                    self.frame_seqs.insert(frame.header.seq);
                    self.frame_count += 1;
                    within_limit(self.frame_count, "recorded frames")?;
                }
            }
        }
        Ok(())
    }

    /// Poses of frames that were not recorded, and commands of frames without a pose,
    /// are of no use: dropped.
    fn keep_replayable(&mut self) {
        let frames = &self.frame_seqs;
        self.poses.retain(|seq, _| frames.contains(seq));
        let poses = &self.poses;
        self.commands.retain(|seq, _| poses.contains_key(seq));
    }
}

/// The most frames (and poses, and commands) replay takes from one recording: 100 000,
/// 55 minutes at 30 fps. What replay keeps per frame (under a kilobyte: its recorded and new
/// pose and command, the comparison) is then bounded too (under 100 MB), whatever the file
/// holds.
pub const MAX_FRAMES: usize = 100_000;

fn within_limit(count: usize, what: &str) -> Result<(), String> {
    if count > MAX_FRAMES {
        return Err(format!(
            "more than {MAX_FRAMES} {what}: replay takes at most {MAX_FRAMES} frames (55 minutes at 30 fps)"
        ));
    }
    Ok(())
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
    scan.keep_replayable();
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
        if present.len() > 12 {
            present.truncate(12);
            present.push("...");
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    /// Recorded poses beyond [`MAX_FRAMES`] are refused: what a file can make replay keep
    /// is bounded, however many messages it holds.
    #[test]
    fn more_poses_than_replay_takes_are_refused() {
        let channel = RecordedChannel {
            topic: Channel::RawPose.topic().to_owned(),
            schema_name: raw::RawSchema::pose().type_name.to_owned(),
            schema_encoding: "jsonschema".into(),
            schema_data: Arc::from(&b"{}"[..]),
            message_encoding: "json".into(),
        };
        let mcap_channel = Arc::new(mcap::Channel {
            id: 1,
            topic: channel.topic.clone(),
            schema: None,
            message_encoding: "json".into(),
            metadata: Default::default(),
        });
        let mut scan = Scan::default();
        for seq in 0..=MAX_FRAMES as u64 {
            let pose = PoseEstimate {
                frame_seq: seq,
                ..Default::default()
            };
            let data = raw::pose_estimate_json(&pose).to_string();
            let message = mcap::Message {
                channel: mcap_channel.clone(),
                sequence: seq as u32,
                log_time: seq,
                publish_time: seq,
                data: data.as_bytes().into(),
            };
            let result = scan.take(Item::Message {
                channel: &channel,
                message: &message,
            });
            if seq < MAX_FRAMES as u64 {
                result.unwrap();
            } else {
                let e = result.unwrap_err();
                assert!(e.contains("more than 100000 recorded poses"), "{e}");
            }
        }
    }
}

//! A topic's messages as JSON objects (the same encoding as the recording's raw channels)
//! and as one human-readable line.

use keepsight_msgs::topics::TopicId;
use serde_json::Value;

/// A message as the `echo` line: `key=value` pairs, nested objects flattened with dots
/// (`pose.x_m=1.25`), keys in alphabetical order.
pub fn text_line(v: &Value) -> String {
    let mut out = Vec::new();
    flatten("", v, &mut out);
    out.join(" ")
}

fn flatten(prefix: &str, v: &Value, out: &mut Vec<String>) {
    match v {
        Value::Object(map) => {
            for (k, v) in map {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v, out);
            }
        }
        Value::String(s) => out.push(format!("{prefix}={s}")),
        other => out.push(format!("{prefix}={other}")),
    }
}

/// The time a message carries for rate statistics (its publisher's own stamp, ns): frames
/// and poses their capture/publish time, commands their publish time, plant states and
/// statuses their time.
pub fn stamp_ns(topic: TopicId, v: &Value) -> Option<u64> {
    let key = match topic {
        TopicId::CameraFrame => "capture_time_ns",
        TopicId::VisionPose | TopicId::ControlCommand => "publish_time_ns",
        TopicId::PlantState | TopicId::ControlStatus => "time_ns",
    };
    v.get(key)?.as_u64()
}

/// The sequence number a message carries, if any: frames, commands and plant states their
/// own `seq`, poses their frame's.
pub fn seq(topic: TopicId, v: &Value) -> Option<u64> {
    let key = match topic {
        TopicId::CameraFrame | TopicId::ControlCommand | TopicId::PlantState => "seq",
        TopicId::VisionPose => "frame_seq",
        TopicId::ControlStatus => return None,
    };
    v.get(key)?.as_u64()
}

/// `control/status` as JSON (without the recording's extra bearing field, which is not
/// part of the message).
pub fn status_json(s: &keepsight_msgs::ControlStatus) -> Value {
    let mut v = keepsight_mcap::raw::status_json(s, 0.0);
    if let Some(m) = v.as_object_mut() {
        m.remove("phi_rad");
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use keepsight_msgs::{PlantState, Pose2};

    #[test]
    fn a_state_flattens_into_one_line_with_unit_bearing_names() {
        let s = PlantState {
            seq: 3,
            time_ns: 5,
            pose: Pose2 {
                x_m: 1.5,
                y_m: -0.5,
                psi_rad: 0.25,
            },
            ..PlantState::default()
        };
        let v = keepsight_mcap::raw::state_json(&s);
        let line = text_line(&v);
        for part in [
            "seq=3",
            "time_ns=5",
            "pose.x_m=1.5",
            "pose.y_m=-0.5",
            "pose.psi_rad=0.25",
            "watchdog=",
        ] {
            assert!(
                line.split(' ').any(|p| p.starts_with(part)),
                "{part} in {line}"
            );
        }
        assert_eq!(stamp_ns(TopicId::PlantState, &v), Some(5));
        let st = status_json(&keepsight_msgs::ControlStatus::default());
        assert!(st.get("phi_rad").is_none() && st.get("e_r_m").is_some());
    }
}

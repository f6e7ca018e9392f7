//! The truth side-car of a recording: one CSV row per frame with its sequence number, capture
//! time and the true pose it was rendered from, so a played-back recording still carries
//! ground truth.

use crate::error::CameraError;
use keepsight_msgs::Pose2;
use std::io::Write;
use std::path::{Path, PathBuf};

/// CSV header of the side-car.
pub const TRUTH_HEADER: &str = "seq,capture_time_ns,x_m,y_m,psi_rad";

/// One frame's truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthRow {
    /// Frame sequence number.
    pub seq: u64,
    /// Capture time, ns.
    pub capture_time_ns: u64,
    /// True pose (absent for frames recorded without truth).
    pub pose: Option<Pose2>,
}

/// Side-car path of a recording: `run.mkv` → `run.truth.csv`; for an image-sequence pattern
/// the printf field is dropped: `frames/img_%05d.png` → `frames/img.truth.csv`.
pub fn truth_path(recording: &Path) -> PathBuf {
    let stem = recording
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let stem = match stem.find('%') {
        Some(i) => {
            let end = stem[i..].find('d').map_or(stem.len(), |j| i + j + 1);
            format!("{}{}", &stem[..i], &stem[end..])
        }
        None => stem,
    };
    let stem = stem.trim_matches(|c| c == '_' || c == '-' || c == '.');
    let stem = if stem.is_empty() { "recording" } else { stem };
    recording.with_file_name(format!("{stem}.truth.csv"))
}

/// Formats one row (f64 printed in shortest round-trip form, so reading back is exact).
pub fn format_row(row: &TruthRow) -> String {
    match row.pose {
        Some(p) => format!(
            "{},{},{:?},{:?},{:?}",
            row.seq, row.capture_time_ns, p.x_m, p.y_m, p.psi_rad
        ),
        None => format!("{},{},,,", row.seq, row.capture_time_ns),
    }
}

/// Writes rows to `path` with the header.
pub fn write_truth(path: &Path, rows: &[TruthRow]) -> Result<(), CameraError> {
    let io = |source| CameraError::Io {
        path: path.to_owned(),
        source,
    };
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
    writeln!(f, "{TRUTH_HEADER}").map_err(io)?;
    for row in rows {
        writeln!(f, "{}", format_row(row)).map_err(io)?;
    }
    f.flush().map_err(io)
}

/// Reads a side-car written by [`write_truth`].
pub fn read_truth(path: &Path) -> Result<Vec<TruthRow>, CameraError> {
    let text = std::fs::read_to_string(path).map_err(|source| CameraError::Io {
        path: path.to_owned(),
        source,
    })?;
    let bad = |line: usize, reason: String| CameraError::TruthFile {
        path: path.to_owned(),
        line,
        reason,
    };
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == TRUTH_HEADER => {}
        _ => return Err(bad(1, format!("expected header `{TRUTH_HEADER}`"))),
    }
    let mut rows = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 5 {
            return Err(bad(i + 1, format!("expected 5 fields, got {}", f.len())));
        }
        let int = |s: &str| {
            s.parse::<u64>()
                .map_err(|e| bad(i + 1, format!("`{s}`: {e}")))
        };
        let float = |s: &str| {
            s.parse::<f64>()
                .map_err(|e| bad(i + 1, format!("`{s}`: {e}")))
        };
        let pose = if f[2].is_empty() {
            None
        } else {
            Some(Pose2 {
                x_m: float(f[2])?,
                y_m: float(f[3])?,
                psi_rad: float(f[4])?,
            })
        };
        rows.push(TruthRow {
            seq: int(f[0])?,
            capture_time_ns: int(f[1])?,
            pose,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn side_car_paths() {
        assert_eq!(
            truth_path(Path::new("/r/run.mkv")),
            Path::new("/r/run.truth.csv")
        );
        assert_eq!(
            truth_path(Path::new("frames/img_%05d.png")),
            Path::new("frames/img.truth.csv")
        );
    }

    #[test]
    fn rows_round_trip_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.truth.csv");
        let rows = vec![
            TruthRow {
                seq: 0,
                capture_time_ns: 5,
                pose: Some(Pose2 {
                    x_m: -1.2345678901234567,
                    y_m: 0.1 + 0.2,
                    psi_rad: -3.0,
                }),
            },
            TruthRow {
                seq: 1,
                capture_time_ns: 33_333_338,
                pose: None,
            },
        ];
        write_truth(&path, &rows).unwrap();
        assert_eq!(read_truth(&path).unwrap(), rows);
        std::fs::write(&path, "seq,capture_time_ns,x_m,y_m,psi_rad\n1,2,x,3,4\n").unwrap();
        let e = read_truth(&path).unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
    }
}

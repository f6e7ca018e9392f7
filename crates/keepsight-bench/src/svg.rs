//! `latency.svg`: one-way latency against payload size, log-log, both transports (p50 and
//! p99), one panel per wake-up mode.

use crate::ids;
use crate::model::BenchFile;
use crate::transport::{PAYLOADS, TransportKind, WakeMode};
use keepsight_report::plot::PlotError;
use plotters::prelude::*;
use std::path::Path;

const ZERO_COPY: RGBColor = RGBColor(0x1f, 0x77, 0xb4);
const SOCKET: RGBColor = RGBColor(0xd6, 0x27, 0x28);

fn bytes_label(b: f64) -> String {
    if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else if b >= 1e3 {
        format!("{:.0} KB", b / 1e3)
    } else {
        format!("{b:.0} B")
    }
}

fn us_label(u: f64) -> String {
    if u >= 1.0 {
        format!("{u:.0}")
    } else {
        format!("{u:.2}")
    }
}

/// The points (payload bytes, µs) of one series.
fn series(b: &BenchFile, t: TransportKind, w: WakeMode, p99: bool) -> Vec<(f64, f64)> {
    PAYLOADS
        .iter()
        .filter_map(|&(_, bytes)| {
            b.stats(&ids::transport_latency(t, w, bytes))
                .map(|s| (bytes as f64, if p99 { s.p99 } else { s.p50 } / 1e3))
        })
        .collect()
}

/// Draws `latency.svg`.
pub fn draw(path: &Path, b: &BenchFile) -> Result<(), PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError {
        path: path.display().to_string(),
        reason: e.to_string(),
    };
    let all: Vec<f64> = TransportKind::ALL
        .iter()
        .flat_map(|&t| WakeMode::ALL.iter().map(move |&w| (t, w)))
        .flat_map(|(t, w)| [series(b, t, w, false), series(b, t, w, true)])
        .flatten()
        .map(|(_, y)| y)
        .filter(|y| *y > 0.0)
        .collect();
    let y_min = all.iter().copied().fold(f64::INFINITY, f64::min);
    let y_max = all.iter().copied().fold(0.0, f64::max);
    let (y_lo, y_hi) = if y_min.is_finite() && y_max > 0.0 {
        (y_min * 0.5, y_max * 2.0)
    } else {
        (0.01, 10_000.0)
    };
    let root = SVGBackend::new(path, (1500, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (title, body) = root.split_vertically(40);
    title
        .titled(
            &format!(
                "keepsight bench: one-way latency vs payload, zero-copy (iceoryx2) vs copying (Unix socket){}",
                if b.quick { " [quick]" } else { "" }
            ),
            ("sans-serif", 20),
        )
        .map_err(|e| err(&e))?;
    let panels = body.split_evenly((1, WakeMode::ALL.len()));
    for (area, w) in panels.iter().zip(WakeMode::ALL) {
        let caption = match w {
            WakeMode::Event => "event wake-up, idle CPUs polling",
            WakeMode::Busy => "busy polling",
            WakeMode::EventCpuSleep => "event wake-up, idle CPUs may sleep",
        };
        let mut chart = ChartBuilder::on(area)
            .caption(caption, ("sans-serif", 18))
            .margin(14)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((40f64..4.5e6f64).log_scale(), (y_lo..y_hi).log_scale())
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("payload")
            .y_desc("latency, µs")
            .x_label_formatter(&|v| bytes_label(*v))
            .y_label_formatter(&|v| us_label(*v))
            .draw()
            .map_err(|e| err(&e))?;
        for t in TransportKind::ALL {
            let color = match t {
                TransportKind::ZeroCopy => ZERO_COPY,
                TransportKind::Socket => SOCKET,
            };
            for p99 in [false, true] {
                let pts = series(b, t, w, p99);
                let style = if p99 {
                    color.mix(0.45).stroke_width(2)
                } else {
                    color.stroke_width(3)
                };
                let label = format!("{} {}", t.name(), if p99 { "p99" } else { "p50" });
                chart
                    .draw_series(LineSeries::new(pts.clone(), style))
                    .map_err(|e| err(&e))?
                    .label(label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 4, style.filled())))
                    .map_err(|e| err(&e))?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

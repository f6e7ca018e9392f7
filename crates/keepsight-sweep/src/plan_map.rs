//! `keepsight plan --svg`: the shortest path that keeps the landmark in view beside the path
//! the configured law drives, over the scene every map shares
//! ([`keepsight_report::plot::world_map`]).

use keepsight_config::Config;
use keepsight_report::plot::{PlotError, draw_legend, world_map};
use plotters::prelude::*;
use std::path::Path;

const PLANNED: RGBColor = RGBColor(0x1a, 0x9e, 0x3f);
const DRIVEN: RGBColor = RGBColor(0xd9, 0x5f, 0x02);

/// One polyline of the figure: its legend label and its points, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct Polyline {
    /// The legend entry.
    pub label: String,
    /// The points in order, (x, y) in metres.
    pub points: Vec<(f64, f64)>,
}

/// Draws `planned` (green) and `driven` (orange) over the scene into the SVG file `path`.
pub fn plan_map(
    path: &Path,
    config: &Config,
    caption: &str,
    planned: &Polyline,
    driven: &Polyline,
) -> Result<(), PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError {
        path: path.display().to_string(),
        reason: e.to_string(),
    };
    let reach = planned
        .points
        .iter()
        .chain(&driven.points)
        .map(|(x, y)| x.hypot(*y))
        .fold(config.r_max_m(), f64::max)
        * 1.08;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut chart = world_map(&root, caption, config, reach).map_err(|e| err(&e))?;
        for (line, color) in [(planned, PLANNED), (driven, DRIVEN)] {
            chart
                .draw_series(LineSeries::new(
                    line.points.iter().copied(),
                    color.stroke_width(2),
                ))
                .map_err(|e| err(&e))?
                .label(line.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        draw_legend(&mut chart).map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    keepsight_report::output::save_svg(path, &svg)
}

//! `trajectory.svg` (path, the shortest path from the start, annulus, switching surfaces,
//! landmark, FOV wedges at intervals)
//! and `errors.svg` (e_r and e_theta over time), like the paper's Fig. 6.

use crate::output::save_svg;
use crate::trajectory::TrajectoryRow;
use keepsight_config::Config;
use keepsight_report::plot::{PlotError, WorldChart, draw_legend, world_map};
use plotters::prelude::*;
use std::path::Path;

/// Number of FOV wedges drawn along the path.
const WEDGES: usize = 14;

fn plot_err(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> PlotError + '_ {
    move |e| PlotError {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// Draws the path over the annulus with the camera's field of view at intervals.
pub fn trajectory_svg(
    path: &Path,
    config: &Config,
    rows: &[TrajectoryRow],
) -> Result<(), PlotError> {
    let err = plot_err(path);
    let reach = rows.iter().map(|r| r.r).fold(config.r_max_m(), f64::max) * 1.1;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let caption = format!("keepsight trajectory: {}", config.scenario.name);
        let mut chart = world_map(&root, &caption, config, reach).map_err(|e| err(&e))?;
        let half_fov = config.camera.intrinsics().half_hfov_rad();
        let wedge_len = config.r_star_m() * 0.35;
        let every = (rows.len() / WEDGES).max(1);
        for r in rows.iter().step_by(every) {
            let edge = |side: f64| {
                let a = r.psi + side * half_fov;
                (r.x + wedge_len * a.cos(), r.y + wedge_len * a.sin())
            };
            chart
                .draw_series(std::iter::once(Polygon::new(
                    vec![(r.x, r.y), edge(1.0), edge(-1.0)],
                    RGBColor(0xff, 0xa5, 0x00).mix(0.18).filled(),
                )))
                .map_err(|e| err(&e))?;
        }
        chart
            .draw_series(LineSeries::new(
                rows.iter().map(|r| (r.x, r.y)),
                RED.stroke_width(2),
            ))
            .map_err(|e| err(&e))?
            .label("path")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
        draw_shortest_path(&mut chart, config).map_err(|e| err(&e))?;
        if let Some(first) = rows.first() {
            chart
                .draw_series(std::iter::once(Circle::new(
                    (first.x, first.y),
                    5,
                    RED.filled(),
                )))
                .map_err(|e| err(&e))?
                .label("start")
                .legend(|(x, y)| Circle::new((x + 10, y), 4, RED.filled()));
        }
        draw_legend(&mut chart).map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    save_svg(path, &svg)
}

/// Title, axis label, value and colour of one error panel.
type ErrorSeries = (
    &'static str,
    &'static str,
    fn(&TrajectoryRow) -> f64,
    RGBColor,
);

/// Draws e_r = r - r* and e_theta = theta - theta* over time, one panel each.
pub fn errors_svg(path: &Path, config: &Config, rows: &[TrajectoryRow]) -> Result<(), PlotError> {
    let err = plot_err(path);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let panels = root.split_evenly((2, 1));
        let t_max = rows.last().map_or(1.0, |r| r.t_s).max(1e-3);
        let series: [ErrorSeries; 2] = [
            ("e_r = r - r*", "e_r [m]", |r| r.e_r, BLUE),
            (
                "e_theta = theta - theta*",
                "e_theta [deg]",
                |r| r.e_theta.to_degrees(),
                RED,
            ),
        ];
        for (panel, (title, unit, value, color)) in panels.iter().zip(series) {
            let (lo, hi) = rows
                .iter()
                .map(value)
                .fold((0.0f64, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
            let pad = ((hi - lo) * 0.08).max(1e-3);
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!("{title} ({})", config.scenario.name),
                    ("sans-serif", 18),
                )
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..t_max, (lo - pad)..(hi + pad))
                .map_err(|e| err(&e))?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(unit)
                .draw()
                .map_err(|e| err(&e))?;
            chart
                .draw_series(LineSeries::new(
                    vec![(0.0, 0.0), (t_max, 0.0)],
                    BLACK.mix(0.4),
                ))
                .map_err(|e| err(&e))?;
            chart
                .draw_series(LineSeries::new(
                    rows.iter().map(|r| (r.t_s, value(r))),
                    color.stroke_width(2),
                ))
                .map_err(|e| err(&e))?;
        }
        root.present().map_err(|e| err(&e))?;
    }
    save_svg(path, &svg)
}

/// The shortest path that keeps the landmark in view from `scenario.start` (docs/control.md
/// §8), in green beside the driven path; nothing where the planner has none.
fn draw_shortest_path(chart: &mut WorldChart<'_, '_>, config: &Config) -> Result<(), String> {
    let Ok(plan) = keepsight_sweep::planned::square_plan(config) else {
        return Ok(());
    };
    let Ok(samples) = keepsight_planner::sample_path(&plan.plan, 0.01) else {
        return Ok(());
    };
    let green = RGBColor(0x1a, 0x9e, 0x3f);
    chart
        .draw_series(LineSeries::new(
            samples.iter().map(|s| (s.at.x_m, s.at.y_m)),
            green.stroke_width(1),
        ))
        .map_err(|e| e.to_string())?
        .label(format!(
            "shortest path {} (L* {:.2} m)",
            plan.plan.word, plan.plan.length_m
        ))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], green.stroke_width(1)));
    Ok(())
}

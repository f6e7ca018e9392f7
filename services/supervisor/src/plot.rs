//! SVG plots: the sweep's convergence map (start poses coloured by outcome over the
//! annulus, the visible half plane and the landmark).

use crate::sweep::SweepRow;
use keepsight_config::Config;
use keepsight_geometry::Polar;
use plotters::prelude::*;
use std::path::Path;

/// A plot could not be drawn or written.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw {path}: {reason}")]
pub struct PlotError {
    /// The output file.
    pub path: String,
    /// What went wrong.
    pub reason: String,
}

const CONVERGED: RGBColor = RGBColor(0x1a, 0x9e, 0x3f);
const CONVERGED_WITH_FOV_LOSS: RGBColor = RGBColor(0xe6, 0x9f, 0x00);
const FAILED: RGBColor = RGBColor(0xd7, 0x19, 0x1c);

/// Draws `sweep.svg`: one dot per start (green converged, amber converged but the landmark
/// left the image, red not converged) with a tick showing its heading, the annulus
/// r_min..r_max, the line theta = theta*, the LED cone limits, the landmark and the goal.
pub fn sweep_map(path: &Path, config: &Config, rows: &[SweepRow]) -> Result<(), PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError {
        path: path.display().to_string(),
        reason: e.to_string(),
    };
    let reach = rows
        .iter()
        .map(|r| r.start.x.hypot(r.start.y))
        .fold(config.r_max_m(), f64::max)
        * 1.08;
    let root = SVGBackend::new(path, (900, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let converged = rows.iter().filter(|r| r.metrics.converged).count();
    let caption = format!(
        "keepsight sweep: {} of {} converged ({} law)",
        converged,
        rows.len(),
        keepsight_controller::control_law_for(config).name()
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(-reach..reach, -reach..reach)
        .map_err(|e| err(&e))?;
    draw_scene(&mut chart, config, reach).map_err(|e| err(&e))?;
    let tick = reach * 0.025;
    for (color, label, pick) in [
        (CONVERGED, "converged", 0u8),
        (
            CONVERGED_WITH_FOV_LOSS,
            "converged, landmark left the image",
            1,
        ),
        (FAILED, "not converged", 2),
    ] {
        let class = |r: &SweepRow| match (r.metrics.converged, r.metrics.fov_violation_frames) {
            (true, 0) => 0u8,
            (true, _) => 1,
            _ => 2,
        };
        let chosen: Vec<&SweepRow> = rows.iter().filter(|r| class(r) == pick).collect();
        chart
            .draw_series(chosen.iter().map(|r| {
                let psi = r.start.psi_deg.to_radians();
                PathElement::new(
                    vec![
                        (r.start.x, r.start.y),
                        (r.start.x + tick * psi.cos(), r.start.y + tick * psi.sin()),
                    ],
                    color.stroke_width(1),
                )
            }))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(
                chosen
                    .iter()
                    .map(|r| Circle::new((r.start.x, r.start.y), 4, color.filled())),
            )
            .map_err(|e| err(&e))?
            .label(format!("{label} ({})", chosen.len()))
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
    }
    draw_legend(&mut chart).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// Draws the series legend in the upper right corner of a world map.
pub fn draw_legend<'a, 'b>(chart: &mut WorldChart<'a, 'b>) -> Result<(), String>
where
    'b: 'a,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| e.to_string())
}

/// A chart over the world plane, metres.
pub type WorldChart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Draws what every map shares: the mesh, the annulus r_min..r_max (switching surfaces S2
/// and S1), the line theta = theta* (S3), the LED cone limits, the landmark and the goal.
pub fn draw_scene(
    chart: &mut WorldChart<'_, '_>,
    config: &Config,
    reach: f64,
) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let r_min = config.r_star_m();
    let r_max = config.r_max_m();
    let goal = config.scenario.goal.to_pose();
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| err(&e))?;
    let circle = |radius: f64| {
        (0..=360).map(move |d| {
            let a = (d as f64).to_radians();
            (radius * a.cos(), radius * a.sin())
        })
    };
    for (radius, label) in [(r_min, "r_min = r*"), (r_max, "r_max")] {
        chart
            .draw_series(LineSeries::new(
                circle(radius),
                BLUE.mix(0.6).stroke_width(2),
            ))
            .map_err(|e| err(&e))?
            .label(format!("{label} = {radius:.2} m"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    }
    let theta_star = Polar::of(&goal).theta_rad;
    let ray = |angle: f64| vec![(0.0, 0.0), (reach * angle.cos(), reach * angle.sin())];
    chart
        .draw_series(LineSeries::new(
            ray(theta_star),
            BLACK.mix(0.5).stroke_width(1),
        ))
        .map_err(|e| err(&e))?
        .label("S3: theta = theta*")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
    let cone = config.landmark.led_cone_half_angle_deg.to_radians();
    for side in [-1.0, 1.0] {
        chart
            .draw_series(LineSeries::new(
                ray(theta_star + side * cone),
                RGBColor(0x88, 0x88, 0x88).stroke_width(1),
            ))
            .map_err(|e| err(&e))?;
    }
    let lm = config.landmark();
    let half = config.landmark.side_m / 2.0;
    let right = lm.right_w();
    chart
        .draw_series(LineSeries::new(
            vec![
                (-right.x * half, -right.y * half),
                (right.x * half, right.y * half),
            ],
            BLACK.stroke_width(5),
        ))
        .map_err(|e| err(&e))?
        .label("landmark (LED square)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(4)));
    chart
        .draw_series(std::iter::once(TriangleMarker::new(
            (goal.x_m, goal.y_m),
            9,
            MAGENTA.filled(),
        )))
        .map_err(|e| err(&e))?
        .label("goal")
        .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, MAGENTA.filled()));
    Ok(())
}

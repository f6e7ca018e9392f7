//! The sweep's convergence map `sweep.svg`: start poses coloured by outcome over the
//! annulus, the visible half plane and the landmark (drawn with the shared primitives of
//! [`keepsight_report::plot`]).

use crate::metrics::Verdict;
use crate::sweep::SweepRow;
use keepsight_config::Config;
use keepsight_report::plot::{PlotError, draw_legend, world_map};
use plotters::prelude::*;
use std::path::Path;

const CONVERGED: RGBColor = RGBColor(0x1a, 0x9e, 0x3f);
const CONVERGED_WITH_FOV_LOSS: RGBColor = RGBColor(0xe6, 0x9f, 0x00);
const FAILED: RGBColor = RGBColor(0xd7, 0x19, 0x1c);

/// Draws `sweep.svg`: one dot per start (green converged, amber reached the goal but the
/// landmark left the image, red not converged) with a tick showing its heading, the annulus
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
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let converged = rows.iter().filter(|r| r.metrics.converged).count();
        let caption = format!(
            "keepsight sweep: {} of {} converged ({} law)",
            converged,
            rows.len(),
            keepsight_controller::control_law_for(config).name()
        );
        let mut chart = world_map(&root, &caption, config, reach).map_err(|e| err(&e))?;
        let tick = reach * 0.025;
        for (color, label, pick) in [
            (CONVERGED, "converged", 0u8),
            (
                CONVERGED_WITH_FOV_LOSS,
                "reached, landmark left the image",
                1,
            ),
            (FAILED, "not converged", 2),
        ] {
            let class = |r: &SweepRow| match r.metrics.verdict {
                Verdict::Converged => 0u8,
                Verdict::ReachedWithFovViolations => 1,
                Verdict::NotConverged | Verdict::Stopped => 2,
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
    }
    keepsight_report::output::save_svg(path, &svg)
}

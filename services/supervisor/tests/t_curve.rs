//! Each T-curve segment of the ideal law follows eq. (2), r = r0 exp((theta0 - theta) / tan phi),
//! with phi = +-phi~ (and not the printed polar model's exp((theta - theta0) / tan phi)).

mod common;

use common::{run, with_start};
use keepsight_controller::Controller;
use keepsight_msgs::ControlMode;

#[test]
fn ideal_t_curves_are_the_log_spirals_of_eq_2() {
    let mut segments_checked = 0;
    for (x, y, psi_deg) in [
        (-1.375, -2.382, 60.0),
        (-1.375, 2.382, -60.0),
        (-1.6, 1.0, -32.0),
    ] {
        let cfg = with_start("ideal", x, y, psi_deg);
        let phi_edge = Controller::new(&cfg).phi_edge_rad();
        let (sim, _) = run(&cfg);
        let rows = &sim.rows;
        let mut i = 0;
        while i < rows.len() {
            if !matches!(rows[i].mode, ControlMode::DriveOut | ControlMode::DriveIn) {
                i += 1;
                continue;
            }
            let end = (i..rows.len())
                .find(|&j| rows[j].mode != rows[i].mode)
                .unwrap_or(rows.len());
            let seg = &rows[i..end];
            i = end;
            if seg.len() < 10 {
                continue;
            }
            let phi = phi_edge * seg[0].phi.signum();
            let (r0, theta0) = (seg[0].r, seg[0].theta);
            let mut worst = 0.0f64;
            let mut printed_sign_worst = 0.0f64;
            for row in seg {
                let predicted = r0 * ((theta0 - row.theta) / phi.tan()).exp();
                worst = worst.max((row.r / predicted - 1.0).abs());
                let printed = r0 * ((row.theta - theta0) / phi.tan()).exp();
                printed_sign_worst = printed_sign_worst.max((row.r / printed - 1.0).abs());
                // The landmark stays on its edge (after the speed-up transient).
                if row.t_s > seg[0].t_s + 0.5 {
                    assert!(
                        (row.phi - phi).abs() < 0.3f64.to_radians(),
                        "phi {}",
                        row.phi
                    );
                }
            }
            assert!(worst < 2e-3, "segment at t = {}: {worst}", seg[0].t_s);
            let r_span = seg.iter().map(|r| r.r).fold(0.0, f64::max)
                - seg.iter().map(|r| r.r).fold(f64::INFINITY, f64::min);
            if r_span > 0.5 {
                assert!(printed_sign_worst > 0.2, "the test tells the signs apart");
            }
            segments_checked += 1;
        }
    }
    assert!(segments_checked >= 8, "{segments_checked}");
}

//! Mirror symmetry: a start mirrored about the goal's radial line (y -> -y, psi -> -psi for
//! the goal at (-1.2, 0)) gives the mirrored trajectory, with the direction swapped.

mod common;

use common::{run, with_start};
use keepsight_geometry::wrap_angle;
use keepsight_msgs::Direction;

#[test]
fn mirrored_start_gives_the_mirrored_trajectory() {
    for law in ["ideal", "five-mode"] {
        for (x, y, psi_deg) in [
            (-1.375, -2.382, 60.0),
            (-0.8, -0.5, 40.0),
            (-1.9, 0.9, -20.0),
        ] {
            let (a, _) = run(&with_start(law, x, y, psi_deg));
            let (b, _) = run(&with_start(law, x, -y, -psi_deg));
            assert_eq!(a.rows.len(), b.rows.len(), "{law} ({x}, {y})");
            for (p, q) in a.rows.iter().zip(&b.rows) {
                let ctx = format!("{law} ({x}, {y}) t = {}", p.t_s);
                assert!((p.x - q.x).abs() < 1e-6, "{ctx}");
                assert!((p.y + q.y).abs() < 1e-6, "{ctx}");
                assert!(wrap_angle(p.psi + q.psi).abs() < 1e-6, "{ctx}");
                assert!((p.phi + q.phi).abs() < 1e-6, "{ctx}");
                assert_eq!(p.mode, q.mode, "{ctx}");
                let swapped = match p.direction {
                    Direction::Clockwise => Direction::CounterClockwise,
                    Direction::CounterClockwise => Direction::Clockwise,
                    d => d,
                };
                assert_eq!(swapped, q.direction, "{ctx}");
            }
        }
    }
}

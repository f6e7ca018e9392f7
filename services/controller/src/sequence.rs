//! The mode sequence of Sec. V (Fig. 5) for both directions (docs/control.md §4.1):
//! which edge each mode uses, where the sequence starts, and when S3 is reached.

use crate::edge::Edge;
use crate::measurement::Measurement;
use crate::params::Params;
use keepsight_msgs::{ControlMode, Direction};

/// +1 for clockwise (e_theta > 0 shrinks), -1 for counter-clockwise.
pub fn direction_sign(direction: Direction) -> f64 {
    match direction {
        Direction::CounterClockwise => -1.0,
        _ => 1.0,
    }
}

/// Direction of travel for the angular error `e_theta_rad`: e_theta > 0 moves clockwise.
pub fn direction_for(e_theta_rad: f64) -> Direction {
    if e_theta_rad >= 0.0 {
        Direction::Clockwise
    } else {
        Direction::CounterClockwise
    }
}

/// The edge a mode holds the landmark on. Clockwise: modes 1/2 the left edge (phi = +phi~,
/// reached by turning right, not "increase psi" as printed), modes 3/4 the right edge;
/// counter-clockwise mirrors this.
pub fn edge_for(mode: ControlMode, direction: Direction) -> Option<Edge> {
    let first = match direction {
        Direction::CounterClockwise => Edge::Right,
        _ => Edge::Left,
    };
    let other = match first {
        Edge::Left => Edge::Right,
        Edge::Right => Edge::Left,
    };
    match mode {
        ControlMode::RotateToEdge | ControlMode::DriveOut => Some(first),
        ControlMode::RotateToOtherEdge | ControlMode::DriveIn => Some(other),
        _ => None,
    }
}

/// Where the sequence starts for measurement `m`: already on S3 -> mode 5 (or the final
/// rotation when r is also at r*); else mode 1 when r < r_max, mode 3 otherwise (Sec. V).
pub fn initial_mode(p: &Params, m: &Measurement) -> (ControlMode, Direction) {
    let e_theta = p.e_theta_rad(m.theta_rad);
    let direction = direction_for(e_theta);
    let mode = if e_theta.abs() <= p.theta_tolerance_rad {
        if p.e_r_m(m.r_m).abs() <= p.goal_position_tolerance_m {
            ControlMode::FinalRotation
        } else {
            ControlMode::Radial
        }
    } else if m.r_m < p.r_max_m {
        ControlMode::RotateToEdge
    } else {
        ControlMode::RotateToOtherEdge
    };
    (mode, direction)
}

/// Whether S3 (theta = theta*) is reached: e_theta is within tolerance or has crossed zero
/// against the direction of travel.
pub fn theta_surface_reached(p: &Params, e_theta_rad: f64, direction: Direction) -> bool {
    e_theta_rad * direction_sign(direction) <= p.theta_tolerance_rad
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clockwise_and_counter_clockwise_use_mirrored_edges() {
        use ControlMode::*;
        let cw = Direction::Clockwise;
        let ccw = Direction::CounterClockwise;
        assert_eq!(edge_for(RotateToEdge, cw), Some(Edge::Left));
        assert_eq!(edge_for(DriveOut, cw), Some(Edge::Left));
        assert_eq!(edge_for(RotateToOtherEdge, cw), Some(Edge::Right));
        assert_eq!(edge_for(DriveIn, cw), Some(Edge::Right));
        assert_eq!(edge_for(RotateToEdge, ccw), Some(Edge::Right));
        assert_eq!(edge_for(DriveIn, ccw), Some(Edge::Left));
        assert_eq!(edge_for(Radial, cw), None);
    }
}

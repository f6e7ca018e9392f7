//! Word hysteresis: which of the planner's alternatives the tracker follows.

use crate::THROUGH;
use crate::types::Plan;

/// The word class of a plan, with its winding (true: counter-clockwise).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Class {
    kind: Kind,
    ccw: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// No cusp (S, ST, TS, T).
    Monotone,
    /// One cusp, no arc.
    Cusp,
    /// The boundary arc at r_min.
    Arc,
    /// Through the landmark (never kept: it cannot be driven).
    Through,
}

impl Class {
    /// The class of `plan`.
    pub(crate) fn of(plan: &Plan) -> Self {
        let kind = if plan.word == THROUGH {
            Kind::Through
        } else if plan.word.contains('A') {
            Kind::Arc
        } else if plan.word.contains('*') {
            Kind::Cusp
        } else {
            Kind::Monotone
        };
        Self {
            kind,
            ccw: plan.winding > 0.0,
        }
    }
}

/// The plan to follow among `plans` (shortest first, not empty): the one of class
/// `current` if it is at most `hysteresis` (a fraction) longer than the shortest, else the
/// shortest.
pub(crate) fn choose(mut plans: Vec<Plan>, current: Option<Class>, hysteresis: f64) -> Plan {
    let limit_m = plans[0].length_m * (1.0 + hysteresis);
    let keep = current.and_then(|c| {
        plans
            .iter()
            .position(|q| Class::of(q) == c && c.kind != Kind::Through && q.length_m <= limit_m)
    });
    plans.swap_remove(keep.unwrap_or(0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{PlanInput, Point, plan_alternatives};

    #[test]
    fn the_winding_is_kept_while_the_other_is_marginally_shorter() {
        // Start almost opposite the goal: both windings cost nearly the same.
        let alternatives = |theta_rad: f64| {
            plan_alternatives(&PlanInput::new(
                Point::from_polar(2.0, theta_rad),
                Point::new(1.2, 0.0),
                0.45,
                0.3,
            ))
            .expect("valid")
        };
        // From theta = pi + a the counter-clockwise way to theta = 0 is pi - a.
        let ccw_first = alternatives(std::f64::consts::PI + 1e-3);
        let cw_first = alternatives(std::f64::consts::PI - 1e-3);
        assert!(ccw_first[0].winding > 0.0 && cw_first[0].winding < 0.0);
        let current = Class::of(&ccw_first[0]);
        let kept = choose(cw_first.clone(), Some(current), 0.005);
        assert!(kept.winding > 0.0, "{kept:?}");
        // Without hysteresis, or far past the tie, the shortest wins.
        assert!(choose(cw_first, Some(current), 0.0).winding < 0.0);
        let far = alternatives(std::f64::consts::PI - 0.3);
        assert!(choose(far, Some(current), 0.005).winding < 0.0);
    }
}

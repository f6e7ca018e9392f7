//! An independent numerical optimum: Dijkstra over a log-polar lattice of feasible moves.
//!
//! Nodes at rho = ln r_lo + i h_rho, theta = j h_theta (theta periodic, N_theta nodes per
//! turn), with h_rho = h_theta / tan D so that the steepest feasible log-polar slope is a
//! lattice direction. An edge joins nodes (i, j) and (i + a, j + b), 1 <= |a| <= A,
//! |b| <= |a|, by the shorter feasible one of: the log spiral between them (a straight line
//! in (rho, theta) of slope |b h_theta / (a h_rho)| <= tan D, so its tangent keeps the
//! cone; its length is |r' - r| sqrt(1 + slope^2)) and the straight segment between them
//! (when the segment's closest point to the landmark is an end and the line's distance is
//! at most r sin D there). Start and goal are extra nodes joined the same way to every
//! lattice node within A rho-steps, and to each other. Rotations and reversals at the
//! nodes are free, so every lattice path is feasible: its length is never below the
//! infimum L*. It knows nothing of words, cusps or closed forms.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::f64::consts::TAU;

use keepsight_planner::Point;

/// Lattice resolution and reach.
#[derive(Debug, Clone, Copy)]
pub struct Lattice {
    /// Nodes per turn in theta.
    pub n_theta: usize,
    /// Largest |a| of an edge (rho steps).
    pub reach: i64,
}

/// What the search found.
#[derive(Debug, Clone, Copy)]
pub struct LatticeResult {
    /// Length of the shortest lattice path, metres.
    pub length_m: f64,
    /// The lattice's rho step.
    pub h_rho: f64,
    /// Number of lattice nodes.
    pub nodes: usize,
}

/// A straight segment p -> q keeps the landmark within `d_rad` of its radial line at
/// every point and stays at r >= r_lo.
pub fn straight_feasible(p: Point, q: Point, d_rad: f64, r_lo_m: f64) -> bool {
    let (dx, dy) = (q.x_m - p.x_m, q.y_m - p.y_m);
    let len2 = dx * dx + dy * dy;
    if len2 == 0.0 {
        return true;
    }
    let t_foot = -(p.x_m * dx + p.y_m * dy) / len2;
    if t_foot > 0.0 && t_foot < 1.0 {
        return false; // the tangent is perpendicular to the radial line at the foot
    }
    let dist = (p.x_m * q.y_m - p.y_m * q.x_m).abs() / len2.sqrt();
    let r_near = p.r_m().min(q.r_m());
    r_near >= r_lo_m * (1.0 - 1e-12) && dist <= r_near * d_rad.sin() * (1.0 + 1e-12)
}

/// Length of the shorter feasible move between two points in the cone, or None.
fn move_length(p: Point, q: Point, d_rad: f64, r_lo_m: f64) -> Option<f64> {
    let (rp, rq) = (p.r_m(), q.r_m());
    let d_rho = (rq / rp).ln();
    let d_theta = {
        let t = (q.theta_rad() - p.theta_rad()).rem_euclid(TAU);
        if t > std::f64::consts::PI { t - TAU } else { t }
    };
    if straight_feasible(p, q, d_rad, r_lo_m) {
        return Some((q.x_m - p.x_m).hypot(q.y_m - p.y_m));
    }
    if d_rho != 0.0 && d_theta.abs() <= d_rad.tan() * d_rho.abs() * (1.0 + 1e-12) {
        let slope = d_theta / d_rho;
        return Some((rq - rp).abs() * (1.0 + slope * slope).sqrt());
    }
    None
}

/// The shortest lattice path from `start` to `goal` with r in [r_lo, r_hi].
pub fn shortest(
    lattice: Lattice,
    start: Point,
    goal: Point,
    d_rad: f64,
    r_lo_m: f64,
    r_hi_m: f64,
) -> LatticeResult {
    let n_theta = lattice.n_theta;
    let h_theta = TAU / n_theta as f64;
    let h_rho = h_theta / d_rad.tan();
    let n_rho = ((r_hi_m / r_lo_m).ln() / h_rho).ceil() as usize + 1;
    let grid = n_rho * n_theta;
    let (start_id, goal_id) = (grid, grid + 1);
    let node = |id: usize| -> Point {
        match id {
            _ if id == start_id => start,
            _ if id == goal_id => goal,
            _ => Point::from_polar(
                r_lo_m * ((id / n_theta) as f64 * h_rho).exp(),
                (id % n_theta) as f64 * h_theta,
            ),
        }
    };
    // Unit-radius lengths of the stencil's moves, by (a, b): the same at every node.
    let mut stencil = Vec::new();
    for a in (-lattice.reach..=lattice.reach).filter(|a| *a != 0) {
        for b in -a.abs()..=a.abs() {
            let q = Point::from_polar((a as f64 * h_rho).exp(), b as f64 * h_theta);
            if let Some(len) = move_length(Point::new(1.0, 0.0), q, d_rad, 0.0) {
                stencil.push((a, b, len));
            }
        }
    }
    // The extra nodes' edges: to lattice nodes within reach, and to each other.
    let mut extra: Vec<Vec<(usize, f64)>> = vec![Vec::new(); 2];
    for (k, p) in [start, goal].into_iter().enumerate() {
        let i_p = (p.r_m() / r_lo_m).ln() / h_rho;
        let lo = (i_p - lattice.reach as f64).floor().max(0.0) as usize;
        let hi = ((i_p + lattice.reach as f64).ceil() as usize).min(n_rho - 1);
        for i in lo..=hi {
            for j in 0..n_theta {
                let id = i * n_theta + j;
                if let Some(len) = move_length(p, node(id), d_rad, r_lo_m) {
                    extra[k].push((id, len));
                }
            }
        }
    }
    if let Some(len) = move_length(start, goal, d_rad, r_lo_m) {
        extra[0].push((goal_id, len));
    }
    let mut back: Vec<Vec<(usize, f64)>> = vec![Vec::new(); grid];
    for (k, edges) in extra.iter().enumerate() {
        for &(id, len) in edges {
            if id < grid {
                back[id].push((grid + k, len));
            }
        }
    }
    let mut dist = vec![f64::INFINITY; grid + 2];
    let mut heap = BinaryHeap::new();
    dist[start_id] = 0.0;
    heap.push((Reverse(Key(0.0)), start_id));
    while let Some((Reverse(Key(du)), u)) = heap.pop() {
        if du > dist[u] {
            continue;
        }
        if u == goal_id {
            break;
        }
        let mut relax = |v: usize, len: f64, heap: &mut BinaryHeap<_>| {
            let dv = du + len;
            if dv < dist[v] {
                dist[v] = dv;
                heap.push((Reverse(Key(dv)), v));
            }
        };
        if u >= grid {
            for &(v, len) in &extra[u - grid] {
                relax(v, len, &mut heap);
            }
            continue;
        }
        let (i, j) = ((u / n_theta) as i64, (u % n_theta) as i64);
        let r_u = r_lo_m * (i as f64 * h_rho).exp();
        for &(a, b, len) in &stencil {
            let i2 = i + a;
            if i2 < 0 || i2 >= n_rho as i64 {
                continue;
            }
            let j2 = (j + b).rem_euclid(n_theta as i64);
            relax(i2 as usize * n_theta + j2 as usize, r_u * len, &mut heap);
        }
        for &(v, len) in &back[u] {
            relax(v, len, &mut heap);
        }
    }
    LatticeResult {
        length_m: dist[goal_id],
        h_rho,
        nodes: grid,
    }
}

/// An f64 ordered by `total_cmp`, for the heap.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Key(f64);

impl Eq for Key {}

impl PartialOrd for Key {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Key {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

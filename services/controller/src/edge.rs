//! The image edges a rotation mode holds the landmark on, shared by both control laws and
//! the mode sequence (a leaf module: the laws depend on it, it depends on nothing).

/// The image edge the landmark is held on. `Left` is phi = +phi~ (landmark on the robot's
/// left, small u), `Right` is phi = -phi~.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Edge {
    /// Left image edge, phi = +phi~.
    Left,
    /// Right image edge, phi = -phi~.
    Right,
}

impl Edge {
    /// +1 for the left edge, -1 for the right edge (the sign of phi on it).
    pub fn sign(self) -> f64 {
        match self {
            Edge::Left => 1.0,
            Edge::Right => -1.0,
        }
    }
}

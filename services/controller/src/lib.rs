//! keepsight's controllers: the paper's ideal law (Sec. IV) and its five-mode image-feedback
//! law (Sec. V), clockwise and counter-clockwise, with the sign corrections of
//! `docs/control.md` §2-§4 (each module says which), and the shortest-path law that keeps
//! the landmark in view (docs/control.md §8-§9).
//!
//! Pure library: [`Controller::update`] maps one [`Measurement`] to one [`ControlOutput`];
//! [`ControllerNode::step`] maps one `vision/pose` sample to the `control/command` and
//! `control/status` samples, and the IPC service (`main.rs`) and the in-process engine
//! (`keepsight-engine`) both call it. Conventions (docs/design.md §3): phi = wrap(pi + theta - psi) positive to the left,
//! e_theta = wrap(theta - theta*) > 0 moves clockwise, r_min = r*, r_max = factor * r*.

mod controller;
mod edge;
pub mod five_mode;
pub mod ideal;
mod law;
mod measurement;
mod node;
mod output;
mod params;
pub mod sequence;
pub mod shortest_path;

pub use controller::{Controller, control_law_for};
pub use edge::Edge;
pub use five_mode::FiveModeLaw;
pub use ideal::IdealLaw;
pub use law::{ControlLaw, LawCommand};
pub use measurement::{Measurement, bearing_of_u};
pub use node::{ControlStep, ControllerNode};
pub use output::ControlOutput;
pub use params::Params;
pub use shortest_path::ShortestPathLaw;

#[cfg(test)]
mod tests;

//! The base policy: the rule-based controller, also used to start and extend the sampling
//! planners' sequences.

use mb2c_msgs::SetpointBounds;

/// A per-step policy that depends only on the zones' occupancy.
pub trait BasePolicy: Send + Sync {
    /// Writes the action of one step (`2 × zones` values, zone-major heating then cooling) for
    /// the zones' `occupied` flags. The result must satisfy `bounds`.
    fn write_action(&self, occupied: &[bool], bounds: &SetpointBounds, action: &mut [f64]);
}

/// The paper's campus policy: occupied → heating 21.1 °C / cooling 23.3 °C, otherwise the
/// setback 18.3 / 26.7 °C; projected into the bounds in force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CampusRule {
    pub occupied_c: (f64, f64),
    pub unoccupied_c: (f64, f64),
}

impl Default for CampusRule {
    fn default() -> Self {
        Self { occupied_c: (21.1, 23.3), unoccupied_c: (18.3, 26.7) }
    }
}

impl BasePolicy for CampusRule {
    fn write_action(&self, occupied: &[bool], bounds: &SetpointBounds, action: &mut [f64]) {
        for (pair, &occupied) in action.chunks_exact_mut(2).zip(occupied) {
            let (h, c) = if occupied { self.occupied_c } else { self.unoccupied_c };
            let (h, c) = bounds.project(h, c);
            pair[0] = h;
            pair[1] = c;
        }
    }
}

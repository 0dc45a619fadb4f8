//! The base policy: the rule-based controller, also used to start and extend the sampling
//! planners' sequences.

use mb2c_msgs::SetpointBounds;

/// A per-step policy that depends only on the zones' occupancy.
pub trait BasePolicy: Send + Sync {
    /// Writes the action of one step (`2 × zones` values, zone-major heating then cooling) for
    /// the zones' `occupied` flags. The result must satisfy `bounds`.
    fn write_action(&self, occupied: &[bool], bounds: &SetpointBounds, action: &mut [f64]);
}

/// The paper's campus policy (`mb2c_control`), projected into the bounds in force (which may be
/// tighter than the policy's own setpoints).
impl BasePolicy for mb2c_control::RuleBased {
    fn write_action(&self, occupied: &[bool], bounds: &SetpointBounds, action: &mut [f64]) {
        for (pair, &occupied) in action.chunks_exact_mut(2).zip(occupied) {
            let (h, c) = self.setpoints(occupied);
            let (h, c) = bounds.project(h, c);
            pair[0] = h;
            pair[1] = c;
        }
    }
}

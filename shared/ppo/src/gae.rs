//! Generalised advantage estimation (Schulman et al., 2016), as Stable-Baselines3's
//! `RolloutBuffer.compute_returns_and_advantage`.

/// Advantages of one environment's `T` transitions: δ_t = r_t + γ (1 − d_t) V_{t+1} − V_t and
/// A_t = δ_t + γ λ (1 − d_t) A_{t+1}, where `d_t` says transition t ended its episode (then
/// nothing is bootstrapped across it; a time-limit truncation has already added γ V(s_final) to
/// r_t) and V_T = `last_value`, the value of the observation after the rollout. Returns the
/// advantages in `advantages`; the value targets are `advantages + values`.
pub fn gae(
    rewards: &[f64],
    values: &[f64],
    dones: &[bool],
    last_value: f64,
    gamma: f64,
    lambda: f64,
    advantages: &mut [f64],
) {
    let t = rewards.len();
    assert!(values.len() == t && dones.len() == t && advantages.len() == t, "GAE: inputs of unequal length");
    let mut next_advantage = 0.0;
    let mut next_value = last_value;
    for i in (0..t).rev() {
        let not_done = if dones[i] { 0.0 } else { 1.0 };
        let delta = rewards[i] + gamma * not_done * next_value - values[i];
        next_advantage = delta + gamma * lambda * not_done * next_advantage;
        advantages[i] = next_advantage;
        next_value = values[i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_hand_computed_example() {
        // γ = 0.9, λ = 0.5; episode ends after transition 1; V after the rollout 2.0.
        // t = 3: δ = 0.5 + 0.9·2.0 − 1.0 = 1.3;                          A = 1.3
        // t = 2: δ = 1.0 + 0.9·1.0 − 0.5 = 1.4;   A = 1.4 + 0.45·1.3   = 1.985
        // t = 1: done, δ = −1.0 − 2.0 = −3.0;      A = −3.0
        // t = 0: δ = 2.0 + 0.9·2.0 − 1.0 = 2.8;   A = 2.8 + 0.45·(−3)  = 1.45
        let rewards = [2.0, -1.0, 1.0, 0.5];
        let values = [1.0, 2.0, 0.5, 1.0];
        let dones = [false, true, false, false];
        let mut adv = [0.0; 4];
        gae(&rewards, &values, &dones, 2.0, 0.9, 0.5, &mut adv);
        let expected = [1.45, -3.0, 1.985, 1.3];
        for (a, e) in adv.iter().zip(expected) {
            assert!((a - e).abs() < 1e-12, "{adv:?} vs {expected:?}");
        }
    }

    #[test]
    fn lambda_one_gives_discounted_returns_and_zero_gives_td_errors() {
        let rewards = [1.0, 2.0, 3.0];
        let values = [0.5, 0.25, 0.125];
        let dones = [false; 3];
        let mut adv = [0.0; 3];
        gae(&rewards, &values, &dones, 4.0, 0.5, 1.0, &mut adv);
        // Monte Carlo: G_0 = 1 + 0.5·2 + 0.25·3 + 0.125·4 = 3.25.
        assert!((adv[0] + values[0] - 3.25).abs() < 1e-12);
        gae(&rewards, &values, &dones, 4.0, 0.5, 0.0, &mut adv);
        assert!((adv[2] - (3.0 + 0.5 * 4.0 - 0.125)).abs() < 1e-12);
        assert!((adv[0] - (1.0 + 0.5 * 0.25 - 0.5)).abs() < 1e-12);
    }
}

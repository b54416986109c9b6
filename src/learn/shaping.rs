//! Potential-based reward shaping (Ng, Harada and Russell, 1999), opt-in: F = γ·Φ(s′) −
//! Φ(s), with Φ(s) = −strength × the distance to its goal that the lifter observes
//! (`docs/observations.md`: to its nearest owned brick when empty, to a drop zone when
//! loaded; 0 when it has no goal). Shaping of this form changes no policy's ranking, so
//! the optimal policy of the paper's rewards stays optimal, while every decision that
//! brings a lifter closer to its goal pays at once.
//!
//! Transitions that end an episode get no shaping: the simulator resets a factory inside
//! that decision, so the observation after it belongs to a new episode.

use super::ppo::Rollout;
use crate::sim::consts::OBS_GOAL;

/// Φ of one observation.
fn potential(obs: &[f32], strength: f64) -> f64 {
    let g = OBS_GOAL as usize;
    let (distance, no_goal) = (obs[g + 2] as f64, obs[g + 3]);
    if no_goal != 0.0 { 0.0 } else { -strength * distance }
}

/// F of one transition from `obs` to `next_obs`; 0 when the episode ended in it.
pub fn reward(obs: &[f32], next_obs: &[f32], ended: bool, gamma: f64, strength: f64) -> f32 {
    if ended { 0.0 } else { (gamma * potential(next_obs, strength) - potential(obs, strength)) as f32 }
}

/// The shaping reward of every step of the rollout, written into reward column `head`.
pub fn add_rewards(ro: &mut Rollout, head: usize, gamma: f64, strength: f64) {
    let ol = ro.obs_len;
    for i in 0..ro.steps * ro.agents {
        ro.rewards[i * ro.heads + head] =
            reward(&ro.obs[i * ol..(i + 1) * ol], ro.next_obs(i), ro.dones[i], gamma, strength);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::consts::OBS_CELL;

    fn obs_at(distance: f32, no_goal: bool) -> Vec<f32> {
        let mut o = vec![0.0; OBS_CELL as usize];
        o[OBS_GOAL as usize + 2] = distance;
        o[OBS_GOAL as usize + 3] = if no_goal { 1.0 } else { 0.0 };
        o
    }

    /// The discounted sum of F along any path is γᵀΦ(s_T) − Φ(s_0): what makes the shaping
    /// leave every policy's ranking as it was.
    #[test]
    fn shaping_telescopes_along_a_path() {
        let (gamma, strength) = (0.99f64, 10.0);
        let path: Vec<Vec<f32>> =
            [0.5, 0.45, 0.47, 0.3, 0.0, 0.2].iter().enumerate().map(|(i, &d)| obs_at(d, i == 4)).collect();
        let discounted: f64 = path
            .windows(2)
            .enumerate()
            .map(|(t, w)| gamma.powi(t as i32) * reward(&w[0], &w[1], false, gamma, strength) as f64)
            .sum();
        let t = (path.len() - 1) as i32;
        let expected = gamma.powi(t) * potential(&path[path.len() - 1], strength) - potential(&path[0], strength);
        assert!((discounted - expected).abs() < 1e-5, "{discounted} vs {expected}");
        assert!(reward(&path[0], &path[1], false, gamma, strength) > 0.0, "moving closer pays");
        assert_eq!(reward(&path[0], &path[1], true, gamma, strength), 0.0, "an episode's last decision gets none");
    }
}

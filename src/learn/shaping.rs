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

/// The shaping reward of every step of the rollout, written into reward column `head`.
pub fn add_rewards(ro: &mut Rollout, head: usize, gamma: f64, strength: f64) {
    let ol = ro.obs_len;
    for i in 0..ro.steps * ro.agents {
        let f = if ro.dones[i] {
            0.0
        } else {
            gamma * potential(ro.next_obs(i), strength) - potential(&ro.obs[i * ol..(i + 1) * ol], strength)
        };
        ro.rewards[i * ro.heads + head] = f as f32;
    }
}

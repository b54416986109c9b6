//! Reward shaping from the goal distance, opt-in: F = γ·Φ(s′) − Φ(s), with Φ(s) =
//! −strength × the distance to its goal that the lifter observes (`docs/observations.md`:
//! to its nearest owned brick when empty, to a drop zone when loaded; 0 when it has no
//! goal), so every decision that brings a lifter closer to its goal pays at once.
//!
//! With `strict`, this is potential-based shaping (Ng, Harada and Russell, 1999) and
//! changes no policy's ranking. But the goal changes on a pick (to the drop zone) and on
//! a delivery (to the next brick), and there Φ falls by the distance to the new goal: over
//! a round trip the shaping sums to about nothing, and in the decision itself a delivery
//! costs more than its reward. Measured on paper-1, PPO with it delivered no brick.
//! Without `strict` (the default), the decisions where the goal changes get no F: within
//! each leg F still telescopes, so a leg pays strength × its starting distance whatever
//! path it takes, which is the same as a bonus on each pick and delivery proportional to
//! the distance to the next goal. Only whole pick→deliver cycles earn it, but it is not
//! exactly invariant: it favours picks far from the trucks.
//!
//! Transitions that end an episode get no shaping: the simulator resets a factory inside
//! that decision, so the observation after it belongs to a new episode.

use crate::learn::rollout::Rollout;
use crate::sim::consts::{OBS_CARRYING, OBS_GOAL};

/// Φ of one observation.
fn potential(obs: &[f32], strength: f64) -> f64 {
    let g = OBS_GOAL as usize;
    let (distance, no_goal) = (obs[g + 2] as f64, obs[g + 3]);
    if no_goal != 0.0 { 0.0 } else { -strength * distance }
}

fn carrying(obs: &[f32]) -> f32 {
    obs[OBS_CARRYING as usize]
}

/// The shaping signal, resolved from `reward_signals.shaping`.
#[derive(Clone, Copy, Debug)]
pub struct Shaping {
    pub gamma: f64,
    pub strength: f64,
    pub strict: bool,
}

impl Shaping {
    /// F of one transition from `obs` to `next_obs`; 0 when the episode ended in it.
    pub fn reward(&self, obs: &[f32], next_obs: &[f32], ended: bool) -> f32 {
        let goal_changed = carrying(obs) != carrying(next_obs);
        if ended || (goal_changed && !self.strict) {
            return 0.0;
        }
        (self.gamma * potential(next_obs, self.strength) - potential(obs, self.strength)) as f32
    }

    /// F of every step of the rollout, written into reward column `head`.
    pub fn add_rewards(&self, ro: &mut Rollout, head: usize) {
        let ol = ro.obs_len;
        for i in 0..ro.steps * ro.agents {
            ro.rewards[i * ro.heads + head] = self.reward(&ro.obs[i * ol..(i + 1) * ol], ro.next_obs(i), ro.dones[i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::consts::OBS_CELL;

    fn obs_at(distance: f32, no_goal: bool, carrying: bool) -> Vec<f32> {
        let mut o = vec![0.0; OBS_CELL as usize];
        o[OBS_GOAL as usize + 2] = distance;
        o[OBS_GOAL as usize + 3] = if no_goal { 1.0 } else { 0.0 };
        o[OBS_CARRYING as usize] = if carrying { 1.0 } else { 0.0 };
        o
    }

    fn discounted_sum(sh: &Shaping, path: &[Vec<f32>]) -> f64 {
        path.windows(2).enumerate().map(|(t, w)| sh.gamma.powi(t as i32) * sh.reward(&w[0], &w[1], false) as f64).sum()
    }

    /// A path to a brick, a pick, and part of the way to the trucks.
    fn round_trip() -> Vec<Vec<f32>> {
        let legs = [(0.5, false), (0.45, false), (0.47, false), (0.2, false), (0.0, false), (0.3, true), (0.25, true)];
        legs.iter().enumerate().map(|(i, &(d, carrying))| obs_at(d, i == 4, carrying)).collect()
    }

    /// Strict: the discounted sum of F along any path is γᵀΦ(s_T) − Φ(s_0), what makes the
    /// shaping leave every policy's ranking as it was.
    #[test]
    fn strict_shaping_telescopes_along_a_path() {
        let sh = Shaping { gamma: 0.99, strength: 10.0, strict: true };
        let path = round_trip();
        let t = (path.len() - 1) as i32;
        let expected =
            sh.gamma.powi(t) * potential(&path[path.len() - 1], sh.strength) - potential(&path[0], sh.strength);
        let got = discounted_sum(&sh, &path);
        assert!((got - expected).abs() < 1e-5, "{got} vs {expected}");
        assert!(sh.reward(&path[0], &path[1], false) > 0.0, "moving closer pays");
        assert!(sh.reward(&path[4], &path[5], false) < 0.0, "the pick costs the distance to the trucks");
        assert_eq!(sh.reward(&path[0], &path[1], true), 0.0, "an episode's last decision gets none");
    }

    /// Per leg: the pick gets no F, and each leg telescopes on its own.
    #[test]
    fn shaping_per_leg_telescopes_within_each_leg() {
        let sh = Shaping { gamma: 0.99, strength: 10.0, strict: false };
        let path = round_trip();
        assert_eq!(sh.reward(&path[4], &path[5], false), 0.0, "the pick changes the goal: no F");
        let (to_brick, to_truck) = (&path[..5], &path[5..]);
        let leg = |p: &[Vec<f32>]| {
            let t = (p.len() - 1) as i32;
            sh.gamma.powi(t) * potential(&p[p.len() - 1], sh.strength) - potential(&p[0], sh.strength)
        };
        let expected = leg(to_brick) + sh.gamma.powi(5) * leg(to_truck);
        let got = discounted_sum(&sh, &path);
        assert!((got - expected).abs() < 1e-5, "{got} vs {expected}");
    }
}

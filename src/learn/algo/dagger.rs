//! DAgger's labeller: the scripted demonstrator's choice in every state a rollout visits,
//! for every lifter, while the learner drives (see [`super::bc::Bc::add_labelled`]).

use crate::demonstrator::Demonstrator;
use crate::sim::rules::propose_moves::move_as_velocity;
use crate::sim::scenario::Scenario;
use crate::sim::state::World;
use crate::sim::vecenv::VecEnv;

pub struct Labeller {
    scenario: Scenario,
    demo: Demonstrator,
    moves: Vec<u32>,
    /// Labels of the states seen so far, step-major like a rollout: a move per lifter, or
    /// for a continuous-action scenario its full-speed velocity (2 values).
    pub labels: Vec<u32>,
    pub labels_continuous: Vec<f32>,
}

impl Labeller {
    pub fn new(env: &dyn VecEnv) -> Self {
        let s = env.scenario().clone();
        let n = env.factories() * s.lifters();
        Labeller {
            demo: Demonstrator::new(&s, env.factories()),
            scenario: s,
            moves: vec![0; n],
            labels: vec![],
            labels_continuous: vec![],
        }
    }

    /// Labels the state `world`.
    pub fn label(&mut self, world: &World) {
        self.demo.act(&self.scenario, world, &mut self.moves);
        if self.scenario.params.continuous != 0 {
            self.labels_continuous.extend(self.moves.iter().flat_map(|&m| move_as_velocity(m)));
        } else {
            self.labels.extend_from_slice(&self.moves);
        }
    }

    /// Hands over the labels gathered so far.
    pub fn take(&mut self) -> (Vec<u32>, Vec<f32>) {
        (std::mem::take(&mut self.labels), std::mem::take(&mut self.labels_continuous))
    }
}

//! Vector environments: F factories stepped together, with gym-style auto-reset.
//!
//! [`VecEnv`] is the interface both paths share; [`CpuVecEnv`] is the reference path,
//! parallel over factories with rayon and allocation-free per step.

use crate::sim::consts::*;
use crate::sim::layout::{EventTotals, FactoryStats, Params, ResetRequest, StepEvents};
use crate::sim::rng::{RngKey, draw};
use crate::sim::rules;
use crate::sim::scenario::Scenario;
use crate::sim::state::{Dims, World};
use serde::Serialize;

/// One step's actions for every lifter of every factory, factory-major.
#[derive(Clone, Copy, Debug)]
pub enum Actions<'a> {
    /// One action index per lifter.
    Discrete(&'a [u32]),
    /// (vx, vy) in [-1, 1]² per lifter.
    Continuous(&'a [f32]),
}

/// The interface of both simulation paths.
pub trait VecEnv {
    fn scenario(&self) -> &Scenario;
    fn factories(&self) -> usize;
    /// Resets every factory to episode 0 and computes the first observations. Every
    /// buffer is reused, so a view over the observations stays valid (the Python API
    /// hands out such views).
    fn reset(&mut self) -> anyhow::Result<()>;
    /// Restarts every factory at episode 0 of `scenario`, which must have this
    /// environment's sizes: in practice the same scenario loaded with another seed.
    /// Buffers are reused as by [`Self::reset`].
    fn restart(&mut self, scenario: &Scenario) -> anyhow::Result<()>;
    /// Advances every factory by one decision — `decision_period` steps with the actions
    /// held — and observes; finished episodes reset in place.
    fn step(&mut self, actions: Actions<'_>) -> anyhow::Result<()>;
    /// `obs_len` floats per lifter, factory-major.
    fn observations(&mut self) -> anyhow::Result<&[f32]>;
    /// The last decision's reward per lifter: its steps' rewards summed.
    fn rewards(&mut self) -> anyhow::Result<&[f32]>;
    /// 1 for each factory whose episode ended with the last decision.
    fn dones(&mut self) -> anyhow::Result<Vec<u32>>;
    /// The events of the last decision's last step, per lifter.
    fn events(&mut self) -> anyhow::Result<&[StepEvents]>;
    /// The whole integer state.
    fn world(&mut self) -> anyhow::Result<&World>;
    /// The state with at least `fields` current: the GPU path reads back only those,
    /// and the others may be stale.
    fn fields(&mut self, _fields: &[crate::sim::state::Field]) -> anyhow::Result<&World> {
        self.world()
    }
    /// Per factory: bricks spawned and delivered, collections, episodes. The GPU path
    /// reads back only these, where [`Self::world`] reads every buffer.
    fn stats(&mut self) -> anyhow::Result<&[FactoryStats]> {
        Ok(&self.world()?.stats)
    }
    fn lifters(&self) -> usize {
        self.scenario().lifters()
    }
    /// The concrete environment, for a caller that can do more with one kind (a trainer
    /// keeping its rollout on the GPU downcasts to the GPU environment).
    fn as_any(&mut self) -> &mut dyn std::any::Any;
}

/// Checks a step's actions: the right count, and each one valid for the scenario.
pub fn validate_actions(s: &Scenario, factories: usize, actions: Actions<'_>) -> anyhow::Result<()> {
    let agents = factories * s.lifters();
    let continuous = s.params.continuous != 0;
    match actions {
        Actions::Discrete(a) => {
            anyhow::ensure!(!continuous, "this scenario takes continuous actions, got discrete ones");
            anyhow::ensure!(a.len() == agents, "expected {agents} actions (factories × lifters), got {}", a.len());
            let n = s.action_dim() as u32;
            if let Some(i) = a.iter().position(|&x| x >= n) {
                anyhow::bail!("action {} for lifter {i} is not one of the {n} discrete actions", a[i]);
            }
        }
        Actions::Continuous(a) => {
            anyhow::ensure!(continuous, "this scenario takes discrete actions, got continuous ones");
            anyhow::ensure!(
                a.len() == 2 * agents,
                "expected {} action values (2 per lifter), got {}",
                2 * agents,
                a.len()
            );
            if let Some(i) = a.iter().position(|x| !x.is_finite()) {
                anyhow::bail!("action value {i} is {}, not a finite number", a[i]);
            }
        }
    }
    Ok(())
}

/// Copies actions into the action words of the state (f32 bits for continuous actions).
pub fn encode_actions(actions: Actions<'_>, words: &mut [u32]) {
    match actions {
        Actions::Discrete(a) => words.copy_from_slice(a),
        Actions::Continuous(a) => words.iter_mut().zip(a).for_each(|(w, x)| *w = x.to_bits()),
    }
}

/// A world whose factories are all about to start their first episode: asked for a new
/// episode and collection, each at the step its start is staggered to.
pub fn fresh_world(s: &Scenario, factories: usize) -> World {
    let mut w = World::new(s, factories);
    w.requests.fill(ResetRequest { reset: 1, spawns: 1, step: 0 });
    for (f, c) in w.clock.iter_mut().enumerate() {
        c.step = first_step(s, f as u32);
    }
    w
}

/// `next` prepared to replace `current` in a running environment of `factories`
/// factories, or an error naming the size that differs.
pub fn restart_scenario(current: &Scenario, next: &Scenario, factories: usize) -> anyhow::Result<Scenario> {
    let mut s = next.clone();
    s.params.factories = factories as u32;
    let (have, want) = (Dims::new(current, factories), Dims::new(&s, factories));
    anyhow::ensure!(
        have == want,
        "cannot restart `{}` as `{}`: its sizes differ ({have:?} against {want:?}); make a new environment",
        current.config.name,
        s.config.name
    );
    Ok(s)
}

/// The step at which factory `f` starts its first episode: 0, or with staggered starts a
/// random whole number of decisions before the episode's end.
pub fn first_step(s: &Scenario, f: u32) -> u32 {
    if !s.config.stagger_starts {
        return 0;
    }
    let p = &s.params;
    let key = RngKey { seed: p.seed, factory: f, episode: 0, step: 0, stream: STREAM_STAGGER, item: 0 };
    p.decision_period * (draw(key) % (p.max_steps / p.decision_period))
}

/// Refuses, before anything is allocated, factories whose state, held `copies` times, is
/// more than the `available` bytes of memory (`None`: unknown, nothing refused). Past
/// that the OOM killer ends the process a minute or more in, with no message. A run needs
/// more than its state, so nothing that fits is refused.
pub fn ensure_memory_for(dims: &Dims, copies: usize, available: Option<u64>) -> anyhow::Result<()> {
    let Some(available) = available else { return Ok(()) };
    let per = (dims.state_bytes_per_factory() * copies.max(1)) as u64;
    let need = dims.factories as u64 * per;
    let twice = if copies > 1 { ", twice: the host's mirror and a software adapter's copy" } else { "" };
    anyhow::ensure!(
        need <= available,
        "{} factories hold {:.1} GB of state ({:.1} KB a factory{twice}), more than the {:.1} GB of memory \
         available, which holds the state of at most {} factories",
        dims.factories,
        need as f64 * 1e-9,
        per as f64 * 1e-3,
        available as f64 * 1e-9,
        available / per
    );
    Ok(())
}

/// The memory this machine has available (Linux's `MemAvailable`), or `None` where it
/// does not say.
pub fn available_memory() -> Option<u64> {
    meminfo_bytes("MemAvailable")
}

/// Field `key` of Linux's `/proc/meminfo` (`MemTotal`, `MemAvailable`…) in bytes, or
/// `None` where there is none.
pub fn meminfo_bytes(key: &str) -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kb = info.lines().find_map(|l| l.strip_prefix(key)?.strip_prefix(':'))?.trim().strip_suffix("kB")?;
    Some(kb.trim().parse::<u64>().ok()? * 1024)
}

/// The reference path.
pub struct CpuVecEnv {
    scenario: Scenario,
    world: World,
}

impl CpuVecEnv {
    pub fn new(scenario: &Scenario, factories: usize) -> anyhow::Result<Self> {
        anyhow::ensure!(factories >= 1, "need at least one factory");
        ensure_memory_for(&Dims::new(scenario, factories), 1, available_memory())?;
        let mut s = scenario.clone();
        s.params.factories = factories as u32;
        let world = World::new(&s, factories);
        let mut env = CpuVecEnv { scenario: s, world };
        env.reset()?;
        Ok(env)
    }

    /// Starts from a given state (kernel tests, tools), refused, naming the fault, where
    /// the rules could not have made it ([`World::check_consistent`]).
    pub fn from_world(scenario: &Scenario, world: World) -> anyhow::Result<Self> {
        let mut s = scenario.clone();
        s.params.factories = world.dims.factories as u32;
        world.check_consistent(&s)?;
        Ok(CpuVecEnv { scenario: s, world })
    }

    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// The state, without the `&mut` that [`VecEnv::world`] needs for the GPU path.
    pub fn world_ref(&self) -> &World {
        &self.world
    }
}

impl VecEnv for CpuVecEnv {
    fn scenario(&self) -> &Scenario {
        &self.scenario
    }
    fn factories(&self) -> usize {
        self.world.dims.factories
    }
    fn reset(&mut self) -> anyhow::Result<()> {
        let s = &self.scenario;
        self.world.copy_from(&fresh_world(s, self.world.dims.factories));
        self.world.par_for_each_factory(|mut w| rules::start_factory(s, &mut w));
        Ok(())
    }
    fn restart(&mut self, scenario: &Scenario) -> anyhow::Result<()> {
        self.scenario = restart_scenario(&self.scenario, scenario, self.factories())?;
        self.reset()
    }
    fn step(&mut self, actions: Actions<'_>) -> anyhow::Result<()> {
        validate_actions(&self.scenario, self.factories(), actions)?;
        encode_actions(actions, &mut self.world.actions);
        let s = &self.scenario;
        self.world.par_for_each_factory(|mut w| rules::step_factory(s, &mut w));
        Ok(())
    }
    fn observations(&mut self) -> anyhow::Result<&[f32]> {
        Ok(&self.world.obs)
    }
    fn rewards(&mut self) -> anyhow::Result<&[f32]> {
        Ok(&self.world.decision_reward)
    }
    fn dones(&mut self) -> anyhow::Result<Vec<u32>> {
        Ok(self.world.clock.iter().map(|c| c.done).collect())
    }
    fn events(&mut self) -> anyhow::Result<&[StepEvents]> {
        Ok(&self.world.events)
    }
    fn world(&mut self) -> anyhow::Result<&World> {
        Ok(&self.world)
    }
    fn as_any(&mut self) -> &mut dyn std::any::Any {
        self
    }
}

/// Uniformly random discrete actions from the counter RNG: a function of (seed, factory,
/// step, lifter), so both paths and every rerun see the same ones.
pub fn random_actions(s: &Scenario, factories: usize, step: u32, out: &mut [u32]) {
    let n = s.lifters();
    let dim = s.action_dim() as u32;
    for (a, slot) in out.iter_mut().enumerate() {
        let key = RngKey {
            seed: s.params.seed,
            factory: (a / n) as u32,
            episode: 0,
            step,
            stream: STREAM_RANDOM_ACTION,
            item: (a % n) as u32,
        };
        *slot = draw(key) % dim;
    }
    debug_assert_eq!(out.len(), factories * n);
}

/// Collision counts by kind, summed: contacts begun, or blocked steps.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq, Eq)]
pub struct Collisions {
    pub wall: u64,
    pub lifter: u64,
    pub human: u64,
    pub truck: u64,
    pub obstacle: u64,
    pub machine: u64,
}

impl Collisions {
    /// Summed over lifters' per-kind counts in `HIT_KINDS` order.
    fn sum(per_lifter: impl Iterator<Item = [u32; 6]>) -> Self {
        let mut k = [0u64; 6];
        for counts in per_lifter {
            for (acc, c) in k.iter_mut().zip(counts) {
                *acc += c as u64;
            }
        }
        let [wall, obstacle, machine, truck, human, lifter] = k;
        Collisions { wall, lifter, human, truck, obstacle, machine }
    }

    /// Every kind together.
    pub fn total(&self) -> u64 {
        self.wall + self.lifter + self.human + self.truck + self.obstacle + self.machine
    }

    /// The penalties these collisions cost, kind by kind (a moving machine costs the
    /// obstacle penalty, as `commit_moves::collision_reward`).
    fn penalty(&self, p: &Params) -> f64 {
        self.wall as f64 * p.reward_wall as f64
            + (self.obstacle + self.machine) as f64 * p.reward_obstacle as f64
            + self.truck as f64 * p.reward_truck as f64
            + self.human as f64 * p.reward_human as f64
            + self.lifter as f64 * p.reward_lifter as f64
    }
}

/// Totals over every factory, computed from the integer state alone (so both paths agree
/// on them exactly).
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct Summary {
    pub bricks_delivered: u64,
    pub picks: u64,
    pub collections_completed: u64,
    pub bricks_on_floor: u64,
    pub bricks_carried: u64,
    pub bricks_spawned: u64,
    pub bricks_retired: u64,
    pub episodes_completed: u64,
    /// Collisions as the paper's events: contacts begun, by kind.
    pub contacts: Collisions,
    /// Steps on which a move was blocked, by what blocked it (one contact held for 20
    /// steps is one contact and 20 blocked steps).
    pub blocked_steps: Collisions,
    /// Sum of every lifter's rewards since the start, over the number of lifters;
    /// recomputed from the event counters.
    pub mean_reward_per_lifter: f64,
}

impl Summary {
    /// Bricks that left the accounts: spawned − delivered − on the floor − carried −
    /// retired, which the rules keep at 0.
    pub fn bricks_lost(&self) -> i64 {
        let accounted = self.bricks_delivered + self.bricks_on_floor + self.bricks_carried + self.bricks_retired;
        self.bricks_spawned as i64 - accounted as i64
    }

    pub fn of(s: &Scenario, w: &World) -> Self {
        let sum_totals = |f: fn(&EventTotals) -> u32| w.totals.iter().map(|x| f(x) as u64).sum::<u64>();
        let blocked_steps = Collisions::sum(w.totals.iter().map(EventTotals::blocked_steps));
        let contacts = Collisions::sum(w.totals.iter().map(EventTotals::contacts));
        let (picks, drops) = (sum_totals(|x| x.picks), sum_totals(|x| x.drops));
        let sum = |f: fn(&FactoryStats) -> u32| w.stats.iter().map(|x| f(x) as u64).sum::<u64>();
        let collections = sum(|x| x.collections);
        let p = &s.params;
        let agents = (w.dims.factories * w.dims.lifters) as f64;
        let charged = if p.per_contact != 0 { &contacts } else { &blocked_steps };
        let reward = charged.penalty(p)
            + picks as f64 * p.reward_pick as f64
            + drops as f64 * p.reward_drop as f64
            + collections as f64 * w.dims.lifters as f64 * p.reward_collection as f64;
        Summary {
            bricks_delivered: sum(|x| x.delivered),
            picks,
            collections_completed: collections,
            bricks_on_floor: w.bricks.iter().filter(|b| b.holder == BRICK_ON_FLOOR).count() as u64,
            bricks_carried: w.bricks.iter().filter(|b| b.holder >= 0).count() as u64,
            bricks_spawned: sum(|x| x.spawned),
            bricks_retired: sum(|x| x.retired),
            episodes_completed: sum(|x| x.episodes),
            contacts,
            blocked_steps,
            mean_reward_per_lifter: reward / agents,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factories_past_the_available_memory_are_refused_with_the_count_that_fits() {
        let cfg = crate::sim::scenario::ScenarioConfig::builtin("paper-6", 0).unwrap().unwrap();
        let s = Scenario::compile(cfg, 0).unwrap();
        let dims = Dims::new(&s, 1000);
        let per = dims.state_bytes_per_factory() as u64;
        assert!(per > 1000, "paper-6's state is {per} bytes a factory");
        ensure_memory_for(&dims, 1, Some(1000 * per)).unwrap();
        ensure_memory_for(&dims, 2, None).unwrap();
        let e = ensure_memory_for(&dims, 1, Some(1000 * per - 1)).unwrap_err().to_string();
        assert!(e.starts_with("1000 factories hold ") && e.ends_with("the state of at most 999 factories"), "{e}");
        let e = ensure_memory_for(&dims, 2, Some(1000 * per)).unwrap_err().to_string();
        assert!(e.contains("twice: the host's mirror") && e.ends_with("the state of at most 500 factories"), "{e}");
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn linux_says_how_much_memory_is_available() {
        let a = available_memory().expect("/proc/meminfo has MemAvailable");
        assert!(a > 1 << 20, "{a} bytes available");
    }
}

//! The simulated state of F factories, struct-of-arrays by component: every array is
//! indexed `factory * count + item`, exactly as the GPU buffers of the same names are.

use crate::consts::NONE;
use crate::layout::*;
use crate::scenario::Scenario;
use rayon::prelude::*;

/// Sizes of one factory's arrays.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims {
    pub factories: usize,
    pub lifters: usize,
    pub humans: usize,
    pub machines: usize,
    pub bricks: usize,
    pub slots: usize,
    pub obs: usize,
    /// u32 words of action per lifter: 1 (discrete) or 2 (continuous, f32 bits).
    pub action_words: usize,
}

impl Dims {
    pub fn new(s: &Scenario, factories: usize) -> Self {
        let p = &s.params;
        Dims {
            factories,
            lifters: p.lifters as usize,
            humans: p.humans as usize,
            machines: p.machines as usize,
            bricks: p.bricks as usize,
            slots: p.neighbour_slots as usize,
            obs: p.obs_len as usize,
            action_words: if p.continuous != 0 { 2 } else { 1 },
        }
    }
}

/// All dynamic state. Fields marked "scratch" carry values between the systems of one
/// step and mean nothing between steps.
#[derive(Clone, Debug, PartialEq)]
pub struct World {
    pub dims: Dims,
    // Per lifter.
    pub pos: Vec<Vec2i>,
    pub vel: Vec<Vec2i>,
    pub cargo: Vec<i32>,
    pub health: Vec<Health>,
    /// scratch: where each lifter tries to go.
    pub proposal: Vec<Vec2i>,
    /// scratch: `HIT_*` mask of why the proposal was rejected (0: accepted).
    pub blocked: Vec<u32>,
    /// scratch: the brick each lifter would pick.
    pub candidate: Vec<i32>,
    pub events: Vec<StepEvents>,
    pub totals: Vec<EventTotals>,
    pub reward: Vec<f32>,
    /// `slots` entries per lifter, nearest first, `NONE` when empty.
    pub neighbours: Vec<i32>,
    pub cells: Vec<CellStats>,
    // Per human.
    pub human_pos: Vec<Vec2i>,
    pub walk: Vec<Walk>,
    // Per moving machine.
    pub shuttle: Vec<Shuttle>,
    // Per brick.
    pub bricks: Vec<Brick>,
    pub owner: Vec<i32>,
    // Per factory.
    pub clock: Vec<Clock>,
    pub stats: Vec<FactoryStats>,
    /// `obs` floats per lifter.
    pub obs: Vec<f32>,
    /// `action_words` per lifter: the actions the last step acted on.
    pub actions: Vec<u32>,
}

/// One factory's slices of [`World`], what the rules operate on.
pub struct FactoryMut<'a> {
    pub f: u32,
    pub pos: &'a mut [Vec2i],
    pub vel: &'a mut [Vec2i],
    pub cargo: &'a mut [i32],
    pub health: &'a mut [Health],
    pub proposal: &'a mut [Vec2i],
    pub blocked: &'a mut [u32],
    pub candidate: &'a mut [i32],
    pub events: &'a mut [StepEvents],
    pub totals: &'a mut [EventTotals],
    pub reward: &'a mut [f32],
    pub neighbours: &'a mut [i32],
    pub cells: &'a mut [CellStats],
    pub human_pos: &'a mut [Vec2i],
    pub walk: &'a mut [Walk],
    pub shuttle: &'a mut [Shuttle],
    pub bricks: &'a mut [Brick],
    pub owner: &'a mut [i32],
    pub clock: &'a mut Clock,
    pub stats: &'a mut FactoryStats,
    pub obs: &'a mut [f32],
    pub actions: &'a mut [u32],
}

impl World {
    /// Zeroed state; call [`crate::systems::reset_factory`] on every factory before use.
    pub fn new(s: &Scenario, factories: usize) -> Self {
        let d = Dims::new(s, factories);
        let nl = factories * d.lifters;
        World {
            dims: d,
            pos: vec![Vec2i::default(); nl],
            vel: vec![Vec2i::default(); nl],
            cargo: vec![NONE; nl],
            health: vec![Health::default(); nl],
            proposal: vec![Vec2i::default(); nl],
            blocked: vec![0; nl],
            candidate: vec![NONE; nl],
            events: vec![StepEvents::default(); nl],
            totals: vec![EventTotals::default(); nl],
            reward: vec![0.0; nl],
            neighbours: vec![NONE; factories * stride(d.lifters * d.slots)],
            cells: vec![CellStats::default(); nl],
            human_pos: vec![Vec2i::default(); factories * stride(d.humans)],
            walk: vec![Walk::default(); factories * stride(d.humans)],
            shuttle: vec![Shuttle::default(); factories * stride(d.machines)],
            bricks: vec![Brick::default(); factories * d.bricks],
            owner: vec![NONE; factories * d.bricks],
            clock: vec![Clock::default(); factories],
            stats: vec![FactoryStats::default(); factories],
            obs: vec![0.0; nl * d.obs],
            actions: vec![0; nl * d.action_words],
        }
    }

    /// Runs `body` on every factory, in parallel.
    pub fn par_for_each_factory(&mut self, body: impl Fn(FactoryMut<'_>) + Sync + Send) {
        let d = self.dims;
        let n = d.lifters;
        let lifter = (
            self.pos.par_chunks_mut(n),
            self.vel.par_chunks_mut(n),
            self.cargo.par_chunks_mut(n),
            self.health.par_chunks_mut(n),
            self.proposal.par_chunks_mut(n),
            self.blocked.par_chunks_mut(n),
            self.candidate.par_chunks_mut(n),
            self.events.par_chunks_mut(n),
            self.totals.par_chunks_mut(n),
            self.reward.par_chunks_mut(n),
            self.neighbours.par_chunks_mut(stride(n * d.slots)),
            self.cells.par_chunks_mut(n),
        );
        let rest = (
            self.human_pos.par_chunks_mut(stride(d.humans)),
            self.walk.par_chunks_mut(stride(d.humans)),
            self.shuttle.par_chunks_mut(stride(d.machines)),
            self.bricks.par_chunks_mut(d.bricks),
            self.owner.par_chunks_mut(d.bricks),
            self.clock.par_iter_mut(),
            self.stats.par_iter_mut(),
            self.obs.par_chunks_mut(n * d.obs),
            self.actions.par_chunks_mut(n * d.action_words),
        );
        (lifter, rest).into_par_iter().enumerate().for_each(
            |(f, ((pos, vel, cargo, health, proposal, blocked, candidate, events, totals, reward, neighbours, cells), rest))| {
                let (human_pos, walk, shuttle, bricks, owner, clock, stats, obs, actions) = rest;
                body(FactoryMut {
                    f: f as u32,
                    pos,
                    vel,
                    cargo,
                    health,
                    proposal,
                    blocked,
                    candidate,
                    events,
                    totals,
                    reward,
                    neighbours: &mut neighbours[..n * d.slots],
                    cells,
                    human_pos: &mut human_pos[..d.humans],
                    walk: &mut walk[..d.humans],
                    shuttle: &mut shuttle[..d.machines],
                    bricks,
                    owner,
                    clock,
                    stats,
                    obs,
                    actions,
                })
            },
        );
    }

    /// Runs `body` on factory `f` alone (tests and tools).
    pub fn with_factory<R>(&mut self, f: usize, body: impl FnOnce(FactoryMut<'_>) -> R) -> R {
        let d = self.dims;
        let n = d.lifters;
        let l = f * n..(f + 1) * n;
        let per = |count: usize| f * stride(count)..f * stride(count) + count;
        body(FactoryMut {
            f: f as u32,
            pos: &mut self.pos[l.clone()],
            vel: &mut self.vel[l.clone()],
            cargo: &mut self.cargo[l.clone()],
            health: &mut self.health[l.clone()],
            proposal: &mut self.proposal[l.clone()],
            blocked: &mut self.blocked[l.clone()],
            candidate: &mut self.candidate[l.clone()],
            events: &mut self.events[l.clone()],
            totals: &mut self.totals[l.clone()],
            reward: &mut self.reward[l.clone()],
            neighbours: &mut self.neighbours[per(n * d.slots)],
            cells: &mut self.cells[l.clone()],
            human_pos: &mut self.human_pos[per(d.humans)],
            walk: &mut self.walk[per(d.humans)],
            shuttle: &mut self.shuttle[per(d.machines)],
            bricks: &mut self.bricks[per(d.bricks)],
            owner: &mut self.owner[per(d.bricks)],
            clock: &mut self.clock[f],
            stats: &mut self.stats[f],
            obs: &mut self.obs[per(n * d.obs)],
            actions: &mut self.actions[per(n * d.action_words)],
        })
    }
}

/// Per-factory stride of an entity array: at least one element, so that a kind with no
/// entities still has one (unused) element per factory, as a GPU binding must.
pub fn stride(count: usize) -> usize {
    count.max(1)
}

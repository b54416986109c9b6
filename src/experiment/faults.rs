//! Fault tolerance, measured: the paper claims that a failed lifter's neighbours take over
//! its partition. Each policy runs each variant's scheduled failures on the spec's eval
//! seeds; per run: bricks delivered, bricks lost (spawned − delivered − on the floor −
//! carried − retired, which must be 0), and how long after the first failure a brick on
//! the floor still had no active owner. Seed 0 of the first policy also records every
//! lifter's cell area at each decision (`faults.png`) and, for the first variant with a
//! failure, an animation of the cells (`faults.gif`).

use super::spec::PolicyRef;
use super::{Experiment, read_result, write_result};
use crate::env::{Actor, ScriptedPolicy, make_env, rollout};
use crate::learn::infer::eval::{ActorChoice, MeanSpread, mean_spread};
use crate::learn::infer::policy::{Mode, Policy};
use crate::sim::consts::{BRICK_ON_FLOOR, NONE};
use crate::sim::rules::assign_owners::owner_of;
use crate::sim::scenario::{self, Scenario};
use crate::sim::state::World;
use crate::sim::vecenv::Summary;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultRun {
    pub seed: u32,
    pub bricks_delivered: u64,
    pub bricks_lost: i64,
    /// Bricks on the floor that a failing lifter owned (or carried, and dropped) when it
    /// failed: its orphans.
    pub orphaned_at_failure: u64,
    /// Seconds from the first failure until every brick on the floor had an active owner
    /// again. `assign_owners` reassigns on the step of the failure itself, so this is one
    /// decision, the resolution it is seen at (`None`: no failure, or still unowned at the
    /// end of the run): a check of the rule, not a property of the policy.
    pub seconds_to_new_owners: Option<f64>,
    /// Seconds from the first failure until every orphan had been picked up (by any lifter:
    /// after a repair, perhaps by the one that failed; `None`: no failure, or some orphan
    /// still lay on the floor at the end).
    pub seconds_to_pick_orphans: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultCell {
    pub policy: String,
    pub variant: String,
    pub runs: Vec<FaultRun>,
    pub bricks_delivered: MeanSpread,
    /// Mean bricks over the same policy's first variant's (`None` when that delivered none).
    pub bricks_vs_first_variant: Option<f64>,
    /// Every lifter's cell area (m²) at each decision of seed 0, first policy only.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub areas: Vec<Vec<f32>>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultsResult {
    pub scenario: String,
    pub steps: u32,
    pub seconds_per_decision: f64,
    pub cells: Vec<FaultCell>,
}

/// Seconds per simulated step (the paper's physics step).
const STEP_SECONDS: f64 = 0.1;

/// Floor bricks with no active owner (a world of one factory).
fn unowned_floor_bricks(w: &World) -> u64 {
    let unowned = |o: i32| o == NONE || w.health[o as usize].active == 0;
    (0..w.bricks.len()).filter(|&b| w.bricks[b].holder == BRICK_ON_FLOOR && unowned(owner_of(&w.owner, b))).count()
        as u64
}

/// Each brick's owner (a world of one factory).
fn owners(w: &World) -> Vec<i32> {
    (0..w.bricks.len()).map(|b| owner_of(&w.owner, b)).collect()
}

/// The policy a reference names, loaded (trained ones from their run directory).
pub fn load_policy(ctx: &Experiment, p: &PolicyRef, scenario: &str) -> anyhow::Result<Option<Policy>> {
    let dir = match p {
        PolicyRef::Demonstrator | PolicyRef::Random => return Ok(None),
        PolicyRef::Trainer(t) => {
            let m = ctx.spec.matrix.as_ref().expect("checked: trainers come from the matrix");
            ctx.layout.run(&super::cell_id(scenario, t, m.seeds[0]))
        }
        PolicyRef::Run(d) => d.clone(),
    };
    let nn = crate::learn::nn::device::device(ctx.backend)?;
    Ok(Some(crate::learn::train::load_run_policy(&dir, &nn)?.0))
}

pub fn actor_choice<'a>(p: &PolicyRef, policy: Option<&'a Policy>) -> ActorChoice<'a> {
    match (p, policy) {
        (_, Some(policy)) => ActorChoice::Trained(policy, Mode::Sample),
        (PolicyRef::Random, None) => ActorChoice::Scripted(ScriptedPolicy::Random),
        _ => ActorChoice::Scripted(ScriptedPolicy::Demonstrator),
    }
}

/// One run of one variant; `areas` and `gif` are filled for the recorded seed.
fn fault_run(
    ctx: &Experiment,
    s: &Scenario,
    actor: ActorChoice,
    seed: u32,
    mut areas: Option<&mut Vec<Vec<f32>>>,
    gif: Option<&std::path::Path>,
) -> anyhow::Result<FaultRun> {
    let sc = s.with_seed(seed);
    let period = sc.params.decision_period;
    let decisions = crate::env::decisions_in(&sc, ctx.spec.eval.steps, "eval.steps")?;
    let first_failure = sc.config.faults.scheduled.iter().map(|f| f.step).min();
    let mut env = make_env(&sc, 1, ctx.backend)?;
    let mut a: Box<dyn Actor> = actor.make(&sc, 1, seed);
    let mut orphaned_at_failure = 0;
    // The first decision's end after the failure from which on every floor brick had an
    // active owner.
    let mut resolved_at: Option<u32> = None;
    let mut animation = match gif {
        Some(path) => Some(crate::render::GifWriter::create(path, &sc, crate::render::View::Work, 480, 150)?),
        None => None,
    };
    // Who owned and who held each brick at the end of the previous decision.
    let mut owner_before = owners(env.world()?);
    let mut holder_before: Vec<i32> = env.world()?.bricks.iter().map(|b| b.holder).collect();
    // The failed lifters' bricks not yet picked up by another lifter.
    let mut orphans: Vec<usize> = vec![];
    let mut picked_at: Option<u32> = None;
    rollout(env.as_mut(), a.as_mut(), decisions, |step| {
        let w = step.env.world()?;
        // The decision just taken covered the steps now − period .. now − 1.
        let now = w.clock[0].step;
        if let Some(f) = first_failure.filter(|&f| f < now) {
            if f + period >= now {
                let failed = |l: i32| l >= 0 && w.health[l as usize].active == 0;
                orphans = (0..w.bricks.len())
                    .filter(|&i| {
                        w.bricks[i].holder == BRICK_ON_FLOOR && (failed(owner_before[i]) || failed(holder_before[i]))
                    })
                    .collect();
                orphaned_at_failure = orphans.len() as u64;
            }
            if unowned_floor_bricks(w) > 0 {
                resolved_at = None;
            } else if resolved_at.is_none() {
                resolved_at = Some(now);
            }
            let before = orphans.len();
            orphans.retain(|&i| w.bricks[i].holder == BRICK_ON_FLOOR);
            if orphans.is_empty() && before > 0 {
                picked_at = Some(now);
            }
        }
        owner_before = owners(w);
        holder_before.clear();
        holder_before.extend(w.bricks.iter().map(|b| b.holder));
        if let Some(areas) = areas.as_deref_mut() {
            areas.push(w.cells.iter().map(|c| c.area / 1e4).collect());
        }
        if let Some(g) = animation.as_mut()
            && step.t % 6 == 0
        {
            g.frame(&sc, w, &format!("{} · t = {:.0} s", sc.config.name, now as f64 * STEP_SECONDS))?;
        }
        Ok(())
    })?;
    let sum = Summary::of(&sc, env.world()?);
    let since_failure = |t: Option<u32>| first_failure.zip(t).map(|(f, t)| (t - f) as f64 * STEP_SECONDS);
    let seconds_to_new_owners = since_failure(resolved_at);
    let seconds_to_pick_orphans = if orphaned_at_failure == 0 { None } else { since_failure(picked_at) };
    Ok(FaultRun {
        seed,
        bricks_delivered: sum.bricks_delivered,
        bricks_lost: sum.bricks_lost(),
        orphaned_at_failure,
        seconds_to_new_owners,
        seconds_to_pick_orphans,
    })
}

/// Runs the spec's fault measurement; `None` when it has none, `Some(false)` when its
/// result was already there.
pub fn run(ctx: &Experiment) -> anyhow::Result<Option<bool>> {
    let Some(f) = &ctx.spec.faults else { return Ok(None) };
    let path = ctx.layout.faults();
    if read_result::<FaultsResult>(&path).is_some() {
        return Ok(Some(false));
    }
    let base = scenario::load(&f.scenario, 0)?;
    let mut cells: Vec<FaultCell> = vec![];
    let gif_variant = f.variants.iter().position(|v| !v.faults.is_empty());
    let bar = ctx.bar((f.policies.len() * f.variants.len()) as u64, "fault measurement");
    for (pk, name) in f.policies.iter().enumerate() {
        let p = PolicyRef::parse(name);
        let policy = load_policy(ctx, &p, &f.scenario)?;
        if let Some(policy) = &policy {
            policy.check_fits(&base)?;
        }
        let actor = actor_choice(&p, policy.as_ref());
        let mut first_mean = 0.0;
        for (vk, v) in f.variants.iter().enumerate() {
            let mut cfg = base.config.clone();
            cfg.faults.scheduled = v.faults.clone();
            let s = Scenario::compile(cfg, 0)?;
            let mut areas = vec![];
            let mut runs = vec![];
            for seed in 0..ctx.spec.eval.seeds {
                let record = pk == 0 && seed == 0;
                let gif = (record && gif_variant == Some(vk)).then(|| ctx.layout.dir.join("faults.gif"));
                runs.push(fault_run(ctx, &s, actor, seed, record.then_some(&mut areas), gif.as_deref())?);
            }
            let bricks = mean_spread(&runs.iter().map(|r| r.bricks_delivered as f64).collect::<Vec<_>>());
            if vk == 0 {
                first_mean = bricks.mean;
            }
            cells.push(FaultCell {
                policy: p.label(),
                variant: v.name.clone(),
                bricks_vs_first_variant: (first_mean > 0.0).then(|| bricks.mean / first_mean),
                bricks_delivered: bricks,
                runs,
                areas,
            });
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let r = FaultsResult {
        scenario: f.scenario.clone(),
        steps: ctx.spec.eval.steps,
        seconds_per_decision: base.params.decision_period as f64 * STEP_SECONDS,
        cells,
    };
    write_result(&path, &r)?;
    Ok(Some(true))
}

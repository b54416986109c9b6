//! Scaling: `<family>-N` (`factory-N` or `shared-N`) for each N of the spec — bricks per
//! lifter in the eval protocol for each policy (a trained policy is the matrix's, trained
//! on `trained_on` and transferred: its observations do not depend on N), the simulator's
//! speed under random moves, and the trainer's end-to-end speed.

use super::faults::{actor_choice, load_policy};
use super::spec::{PolicyRef, trainer_name};
use super::{Budget, Experiment, needs_demos, read_result, record_demos, write_config, write_result};
use crate::env::{RandomActor, make_env, rollout};
use crate::learn::infer::eval::MeanSpread;
use crate::learn::train::config::TrainerConfig;
use crate::learn::train::{TrainOptions, train};
use crate::sim::scenario;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicyBricks {
    pub policy: String,
    /// Bricks per lifter over the eval steps, mean and spread over the eval seeds.
    pub bricks_per_lifter: MeanSpread,
    #[serde(default)]
    pub contacts: MeanSpread,
    #[serde(alias = "collisions")]
    pub blocked_steps: MeanSpread,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScalingRow {
    pub lifters: usize,
    pub policies: Vec<PolicyBricks>,
    /// Simulated agent-steps per second of the stepping alone, `factories` factories.
    pub simulator_agent_steps_per_s: f64,
    /// Agent decisions per second of `train` (simulation and learning).
    pub trainer_decisions_per_s: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScalingResult {
    pub factories: usize,
    /// The timed trainer config's name (its file's stem).
    pub trainer: String,
    pub transferred_from: String,
    /// The scenarios measured: `<family>-N`.
    #[serde(default = "factory_family")]
    pub family: String,
    pub rows: Vec<ScalingRow>,
}

/// What results written before `scaling.family` measured.
fn factory_family() -> String {
    "factory".into()
}

pub fn run(ctx: &Experiment) -> anyhow::Result<Option<bool>> {
    let Some(sc) = &ctx.spec.scaling else { return Ok(None) };
    let path = ctx.layout.scaling();
    if read_result::<ScalingResult>(&path).is_some() {
        return Ok(Some(false));
    }
    let trainer = TrainerConfig::load(&sc.trainer)?;
    let refs: Vec<PolicyRef> = sc.policies.iter().map(|p| PolicyRef::parse(p)).collect();
    let mut loaded = vec![];
    for p in &refs {
        loaded.push(load_policy(ctx, p, &sc.trained_on)?);
    }
    let bar = ctx.bar(sc.lifters.len() as u64, "scaling measurement");
    let mut rows = vec![];
    for &n in &sc.lifters {
        let name = sc.scenario(n);
        let s = scenario::load(&name, 0)?;
        let mut policies = vec![];
        for (p, policy) in refs.iter().zip(&loaded) {
            if let Some(policy) = policy {
                policy.check_fits(&s)?;
            }
            let e = ctx.evaluate(&s, actor_choice(p, policy.as_ref()), &p.label())?;
            let per = |m: MeanSpread| MeanSpread { mean: m.mean / n as f64, spread: m.spread / n as f64 };
            policies.push(PolicyBricks {
                policy: p.label(),
                bricks_per_lifter: per(e.bricks_delivered),
                contacts: e.contacts,
                blocked_steps: e.blocked_steps,
            });
        }
        let mut env = make_env(&s, sc.factories, ctx.backend)?;
        let simulator_agent_steps_per_s =
            rollout(env.as_mut(), &mut RandomActor::default(), sc.timed_decisions, |_| Ok(()))?;
        rows.push(ScalingRow {
            lifters: n,
            policies,
            simulator_agent_steps_per_s,
            trainer_decisions_per_s: time_trainer(ctx, &trainer, &name)?,
        });
        bar.inc(1);
    }
    bar.finish_and_clear();
    let r = ScalingResult {
        factories: sc.factories,
        trainer: trainer_name(&sc.trainer),
        transferred_from: sc.trained_on.clone(),
        family: sc.family.clone(),
        rows,
    };
    write_result(&path, &r)?;
    Ok(Some(true))
}

/// Decisions per second of a short training run of `trainer` on `scenario`, in a scratch
/// run directory that is removed afterwards.
fn time_trainer(ctx: &Experiment, trainer: &TrainerConfig, scenario: &str) -> anyhow::Result<f64> {
    let sc = ctx.spec.scaling.as_ref().expect("called for the scaling section");
    // Its own demonstrations: a matrix cell on the same scenario reads demos/<scenario>.demo.
    let demo = ctx.layout.dir.join("demos").join(format!("scaling-{scenario}.demo"));
    if needs_demos(trainer) {
        record_demos(ctx, scenario, 1, &demo)?;
    }
    let config = ctx.layout.dir.join("configs").join(format!("scaling-{scenario}.yaml"));
    let budget = Budget {
        max_steps: sc.train_decisions,
        summary_freq: None,
        checkpoint_interval: None,
        mask_unsafe_moves: None,
    };
    write_config(trainer, &config, &demo, budget)?;
    let runs = ctx.layout.dir.join("scaling-runs");
    let mut o = TrainOptions::new(&config, scenario, scenario);
    o.runs_dir = runs.clone();
    o.factories = sc.factories;
    o.backend = ctx.backend;
    let _ = std::fs::remove_dir_all(o.run_dir());
    let bar = ctx.bar(sc.train_decisions.0, &format!("timing the trainer on {scenario}"));
    o.progress = Some(bar.clone());
    let r = train(&o);
    bar.finish_and_clear();
    let _ = std::fs::remove_dir_all(&runs);
    Ok(r?.decisions_per_s)
}

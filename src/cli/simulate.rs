//! `lifters simulate`: step factories under the random or the scripted policy.

use lifters::env::{decisions_in, make_env, rollout};
use lifters::sim::scenario;
use lifters::sim::vecenv::Summary;
use serde::Serialize;

#[derive(clap::Args, Debug, Clone)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub run: super::RunArgs,
    /// Factories stepped together.
    #[arg(long, default_value_t = 1)]
    pub factories: usize,
    /// Steps of 0.1 s, a whole number of decisions; 3000 is the paper's "first five minutes".
    #[arg(long, default_value_t = 3000)]
    pub steps: u32,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also write the last observations here, as raw little-endian float32, factories ×
    /// lifters × obs_len (numpy: `np.fromfile(FILE, "<f4")`).
    #[arg(long)]
    pub obs_out: Option<std::path::PathBuf>,
}

/// What `simulate --json` prints. Every field but the two speeds is a function of the
/// arguments alone (and, for a trained policy, of its file).
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct SimulateReport {
    pub scenario: String,
    pub policy: String,
    pub backend: String,
    pub factories: usize,
    pub lifters: usize,
    /// Simulated steps of 0.1 s.
    pub steps: u32,
    /// Decisions the policy took per lifter: `steps / decision_period`.
    pub decisions: u32,
    pub decision_period: u32,
    pub seed: u32,
    #[serde(flatten)]
    pub summary: Summary,
    pub bricks_per_lifter: f64,
    /// Simulated agent-steps per second (the policy's time excluded).
    pub agent_steps_per_s: f64,
    /// Agent decisions per second: `agent_steps_per_s / decision_period`.
    pub decisions_per_s: f64,
}

pub fn simulate(a: &SimulateArgs, show_progress: bool) -> anyhow::Result<SimulateReport> {
    let run = &a.run;
    let chosen = run.who.choose(run.backend)?;
    let s = scenario::load(&chosen.scenario, run.seed)?;
    let choice = chosen.actor_choice(&s)?;
    let decisions = decisions_in(&s, a.steps, "--steps")?;
    // The environment before the actor: it refuses more factories than memory holds,
    // before the actor allocates for them.
    let mut env = make_env(&s, a.factories, run.backend)?;
    let mut actor = choice.make(&s, a.factories, run.seed);
    let bar = show_progress.then(|| lifters::env::progress_bar(decisions as u64, "simulating"));
    let rate = rollout(env.as_mut(), actor.as_mut(), decisions, |step| {
        if let Some(b) = &bar
            && step.t % 50 == 0
        {
            b.set_position(step.t as u64);
        }
        Ok(())
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if let Some(path) = &a.obs_out {
        let bytes: Vec<u8> = env.observations()?.iter().flat_map(|x| x.to_le_bytes()).collect();
        std::fs::write(path, bytes).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    }
    let summary = Summary::of(&s, env.world()?);
    let lifters = s.lifters();
    Ok(SimulateReport {
        scenario: chosen.scenario.clone(),
        policy: chosen.label.clone(),
        backend: format!("{:?}", run.backend).to_lowercase(),
        factories: a.factories,
        lifters,
        steps: a.steps,
        decisions,
        decision_period: s.params.decision_period,
        seed: run.seed,
        bricks_per_lifter: summary.bricks_delivered as f64 / (a.factories * lifters) as f64,
        summary,
        agent_steps_per_s: rate,
        decisions_per_s: rate / s.params.decision_period as f64,
    })
}

pub fn run(a: SimulateArgs) -> anyhow::Result<()> {
    let r = simulate(&a, !a.json)?;
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    println!(
        "scenario {} · {} policy · {} factories × {} lifters · {} steps ({} decisions) · seed {}",
        r.scenario, r.policy, r.factories, r.lifters, r.steps, r.decisions, r.seed
    );
    println!("bricks delivered      {:>10}  ({:.1} per lifter)", r.summary.bricks_delivered, r.bricks_per_lifter);
    println!("picks                 {:>10}", r.summary.picks);
    println!("collections completed {:>10}", r.summary.collections_completed);
    println!("bricks on floor       {:>10}", r.summary.bricks_on_floor);
    println!("bricks carried        {:>10}", r.summary.bricks_carried);
    for (name, c) in [("contacts", &r.summary.contacts), ("blocked steps", &r.summary.blocked_steps)] {
        println!(
            "{name:<21} {:>10}  (wall {} · lifter {} · human {} · truck {} · obstacle {} · machine {})",
            c.total(),
            c.wall,
            c.lifter,
            c.human,
            c.truck,
            c.obstacle,
            c.machine
        );
    }
    println!("mean reward / lifter  {:>10.3}", r.summary.mean_reward_per_lifter);
    println!("agent-steps / s       {:>10.0}  ({:.0} decisions / s)", r.agent_steps_per_s, r.decisions_per_s);
    Ok(())
}

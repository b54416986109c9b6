//! The learning subcommands: `record-demos`, `train`, `eval`, `bench-nn` and `plot`.

use crate::cli::choice::choice;
use lifters::env::Backend;
use lifters::learn::data::demos::Demos;
use lifters::learn::infer::eval::{EvalReport, MeanSpread, evaluate};
use lifters::learn::nn::adam::{Adam, AdamConfig};
use lifters::learn::nn::device::{CpuKind, cpu_device};
use lifters::learn::nn::model::{self, ActorCritic, NetworkConfig};
use lifters::learn::nn::tensor::{one_hot, tensor1, tensor2, to_vec};
use lifters::learn::train::curves::{Curves, write_curves};
use lifters::learn::train::{TrainOptions, read_metrics, train};
use lifters::sim::scenario;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args, Debug, Clone)]
pub struct RecordDemosArgs {
    /// A built-in scenario or a TOML file.
    #[arg(long)]
    pub scenario: String,
    /// Whole episodes (max_steps steps each) to record.
    #[arg(long, default_value_t = 8)]
    pub episodes: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u32,
    /// The demo file to write (format: docs/demos.md).
    #[arg(long)]
    pub out: PathBuf,
    /// Probability that a lifter executes a random move instead of the demonstrator's at a
    /// decision (the demonstrator's is still what is recorded): demonstrations of getting
    /// back on track.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub noise: f64,
}

pub fn record_demos(a: RecordDemosArgs) -> anyhow::Result<()> {
    anyhow::ensure!((0.0..=1.0).contains(&a.noise), "--noise {} is outside 0..=1", a.noise);
    let s = scenario::load(&a.scenario, a.seed)?;
    let rounds = a.episodes.div_ceil(16) as u64;
    let decisions = (s.params.max_steps / s.params.decision_period) as u64;
    let bar = lifters::env::progress_bar(rounds * decisions, "recording");
    let d = Demos::record(&s, a.episodes, a.noise, |t| bar.set_position(t))?;
    bar.finish_and_clear();
    d.save(&a.out)?;
    println!(
        "{}: {} episodes × {} lifters × {} decisions of `{}` ({} observation floats, {} bricks delivered)",
        a.out.display(),
        d.episodes,
        d.lifters,
        d.steps,
        d.scenario,
        d.obs_len,
        d.bricks_delivered
    );
    Ok(())
}

#[derive(clap::Args, Debug, Clone)]
pub struct TrainArgs {
    /// Trainer config in ML-Agents' YAML layout (configs/ppo.yaml, sac.yaml, proposed.yaml).
    #[arg(long)]
    pub config: PathBuf,
    /// A built-in scenario or a TOML file.
    #[arg(long)]
    pub scenario: String,
    /// The run's name: everything goes to <runs-dir>/<run-id>/.
    #[arg(long)]
    pub run_id: String,
    #[arg(long, default_value = "runs")]
    pub runs_dir: PathBuf,
    /// Where the simulator and the networks run.
    #[arg(long, value_parser = choice::<Backend>(), default_value = "cpu")]
    pub backend: Backend,
    /// Factories stepped together (each with the scenario's lifters).
    #[arg(long, default_value_t = 16)]
    pub factories: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u32,
    /// Continue the run from its newest checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Override the config's max_steps (agent steps).
    #[arg(long)]
    pub max_steps: Option<u64>,
}

pub fn run_train(a: TrainArgs) -> anyhow::Result<()> {
    let mut o = TrainOptions::new(&a.config, &a.scenario, &a.run_id);
    o.runs_dir = a.runs_dir;
    o.backend = a.backend;
    o.factories = a.factories;
    o.seed = a.seed;
    o.resume = a.resume;
    o.max_steps = a.max_steps;
    o.show_progress = true;
    let r = train(&o)?;
    println!(
        "{}: {} agent decisions in {} updates, {:.1} s ({:.0} decisions/s, {:.0} simulated agent-steps/s)",
        r.run_dir.display(),
        r.steps,
        r.updates,
        r.seconds,
        r.decisions_per_s,
        r.agent_steps_per_s
    );
    let spent: f64 = r.phases.iter().map(|(_, t)| t).sum();
    if spent > 0.0 {
        let parts: Vec<String> =
            r.phases.iter().map(|(name, t)| format!("{name} {t:.1} s ({:.0}%)", 100.0 * t / spent)).collect();
        println!("time spent: {}", parts.join(", "));
    }
    if let Some(row) = r.last_row {
        // Episodes last max_steps steps, so a short window may have seen none end.
        let episodes = if row.mean_reward.is_finite() {
            format!("mean episode return {:.3}", row.mean_reward)
        } else {
            "no episode ended in the window".into()
        };
        println!(
            "last summary: {episodes}, reward per agent step {:.4}, {:.2} bricks/lifter/5 min, policy loss {:.4}, value loss {:.4}, entropy {:.3}",
            row.reward_per_step, row.bricks_per_lifter_5min, row.policy_loss, row.value_loss, row.entropy
        );
    }
    if let Some(m) = r.device_memory {
        let gb = |b: u64| {
            if b < 1_000_000_000 { format!("{:.1} MB", b as f64 * 1e-6) } else { format!("{:.2} GB", b as f64 * 1e-9) }
        };
        let planned = m.planned.map(|p| format!(", planned {} for a rollout and a pass of its update", gb(p)));
        let of = m.memory.map(|b| format!(", of {}", gb(b)));
        println!(
            "device memory: burn's allocator held {} after the run (about its peak){}{}",
            gb(m.reserved),
            planned.unwrap_or_default(),
            of.unwrap_or_default()
        );
    }
    if !r.interrupted {
        println!("curves: {}", r.run_dir.join("curves.png").display());
    }
    Ok(())
}

#[derive(clap::Args, Debug, Clone)]
pub struct PlotArgs {
    /// Runs to overlay (run ids under --runs-dir, or run directories); repeat the flag.
    #[arg(long = "run", required = true)]
    pub runs: Vec<String>,
    #[arg(long, default_value = "runs")]
    pub runs_dir: PathBuf,
    /// The PNG to write.
    #[arg(long, default_value = "curves.png")]
    pub out: PathBuf,
}

pub fn plot(a: PlotArgs) -> anyhow::Result<()> {
    let mut loaded = vec![];
    for run in &a.runs {
        let dir = super::policy::run_dir(&a.runs_dir, run);
        loaded.push((run.clone(), read_metrics(&dir)?));
    }
    let curves: Vec<_> = loaded.iter().map(|(name, rows)| Curves { name, rows }).collect();
    write_curves(&a.out, &curves)?;
    println!("{}: {} runs", a.out.display(), curves.len());
    Ok(())
}

#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    #[command(flatten)]
    pub who: super::policy::PolicyArgs,
    /// Seeds 0..K, one factory each.
    #[arg(long, default_value_t = 5)]
    pub seeds: u32,
    /// Steps per seed; 3000 is the paper's first five minutes.
    #[arg(long, default_value_t = 3000)]
    pub steps: u32,
    #[arg(long, value_parser = choice::<Backend>(), default_value = "cpu")]
    pub backend: Backend,
    #[arg(long)]
    pub json: bool,
}

pub fn run_eval(a: EvalArgs) -> anyhow::Result<()> {
    let chosen = a.who.choose(a.backend)?;
    let s = scenario::load(&chosen.scenario, 0)?;
    let actor = chosen.actor_choice(&s)?;
    let bar = (!a.json).then(|| lifters::env::progress_bar(a.seeds as u64, "evaluating"));
    let r = evaluate(&s, actor, &chosen.label, a.seeds, 0, a.steps, a.backend, || {
        if let Some(b) = &bar {
            b.inc(1);
        }
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        print_eval(&r);
    }
    Ok(())
}

fn print_eval(r: &EvalReport) {
    println!("{} policy on {} · {} lifters · {} steps per seed", r.policy, r.scenario, r.lifters, r.steps);
    println!("{:>6} {:>10} {:>10} {:>13} {:>12}", "seed", "bricks", "contacts", "blocked steps", "mean reward");
    for s in &r.seeds {
        println!(
            "{:>6} {:>10} {:>10} {:>13} {:>12.3}",
            s.seed, s.bricks_delivered, s.contacts, s.blocked_steps, s.mean_reward
        );
    }
    let pm = |m: &MeanSpread, digits: usize| format!("{:.digits$}±{:.digits$}", m.mean, m.spread);
    println!(
        "{:>6} {:>10} {:>10} {:>13} {:>12}",
        "mean",
        pm(&r.bricks_delivered, 1),
        pm(&r.contacts, 1),
        pm(&r.blocked_steps, 1),
        pm(&r.mean_reward, 3)
    );
}

#[derive(clap::Args, Debug, Clone)]
pub struct BenchNnArgs {
    /// Agents per inference batch (64 factories × 6 lifters = 384).
    #[arg(long, default_value_t = 384)]
    pub agents: usize,
    /// Observation floats (157 with the default sensors).
    #[arg(long, default_value_t = 157)]
    pub obs_len: usize,
    #[arg(long, default_value_t = 1024)]
    pub batch_size: usize,
    /// Seconds per measurement.
    #[arg(long, default_value_t = 2.0)]
    pub seconds: f64,
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize, Debug, Clone)]
pub struct BenchNnRow {
    pub backend: String,
    /// Rollout inference: one policy+value forward for `agents` agents, ms.
    pub inference_ms: f64,
    /// One PPO minibatch: forward, backward and Adam step on `batch_size` rows, ms.
    pub train_step_ms: f64,
    /// The backend's matrix-product rate at the first layer's size
    /// (`batch_size` × `obs_len` by `obs_len` × hidden), GFLOP/s: what training's products
    /// run at.
    pub layer_gflops: f64,
    /// Its rate on 1024 × 1024 by 1024 × 1024: the machine's practical peak.
    pub peak_gflops: f64,
}

/// Times the networks of `lifters train` on each CPU backend.
pub fn bench_nn(a: BenchNnArgs) -> anyhow::Result<()> {
    let c = NetworkConfig::new(a.obs_len, 4);
    let rows = [CpuKind::Flex, CpuKind::Ndarray]
        .into_iter()
        .map(|kind| bench_backend(&a, &c, kind))
        .collect::<anyhow::Result<Vec<_>>>()?;
    if a.json {
        println!("{}", serde_json::to_string(&rows)?);
    } else {
        println!(
            "MLP {}→{}×{}→heads; inference on {} agents, training minibatch of {} (ms, mean)",
            a.obs_len, c.hidden_units, c.num_layers, a.agents, a.batch_size
        );
        println!(
            "{:>8} {:>14} {:>14} {:>22} {:>20}",
            "backend", "inference", "train step", "layer product GFLOP/s", "1024³ product GFLOP/s"
        );
        for r in &rows {
            println!(
                "{:>8} {:>14.3} {:>14.3} {:>22.1} {:>20.1}",
                r.backend, r.inference_ms, r.train_step_ms, r.layer_gflops, r.peak_gflops
            );
        }
    }
    Ok(())
}

/// The mean milliseconds of `f` over at least 3 calls and `seconds`, after one warm-up.
fn mean_ms(seconds: f64, mut f: impl FnMut() -> anyhow::Result<()>) -> anyhow::Result<f64> {
    f()?;
    let start = Instant::now();
    let mut n = 0;
    while n < 3 || start.elapsed().as_secs_f64() < seconds {
        f()?;
        n += 1;
    }
    Ok(start.elapsed().as_secs_f64() * 1e3 / n as f64)
}

/// One backend's row: inference, one training step, and matrix products.
fn bench_backend(a: &BenchNnArgs, c: &NetworkConfig, kind: CpuKind) -> anyhow::Result<BenchNnRow> {
    let dev = cpu_device(kind);
    let mut rng = lifters::learn::nn::rand::Rng::new(1);
    let obs: Vec<f32> = (0..a.agents.max(a.batch_size) * a.obs_len).map(|_| rng.unit() as f32).collect();
    let infer = ActorCritic::new(c, &dev)?;
    let inference_ms = mean_ms(a.seconds, || {
        let x = tensor2(&obs[..a.agents * a.obs_len], a.agents, a.obs_len, &dev);
        let (out, v, _) = infer.step(x, None);
        to_vec(out)?;
        to_vec(v)?;
        Ok(())
    })?;
    let ad = dev.clone().autodiff();
    let mut model = ActorCritic::new(c, &ad)?;
    let mut adam = Adam::new(AdamConfig::default());
    let actions: Vec<u32> = (0..a.batch_size).map(|i| (i % 4) as u32).collect();
    let onehot = one_hot(&actions, 4);
    let adv: Vec<f32> = (0..a.batch_size).map(|i| (i as f32 / a.batch_size as f32) - 0.5).collect();
    let train_step_ms = mean_ms(a.seconds, || {
        let x = tensor2(&obs[..a.batch_size * a.obs_len], a.batch_size, a.obs_len, &ad);
        let (out, _) = model.policy_out(x.clone(), None);
        let (v, _) = model.values(x, None);
        let ev = model::evaluate(out, None, tensor2(&onehot, a.batch_size, 4, &ad));
        let loss =
            (ev.logp * tensor1(&adv, &ad)).mean().neg() + v.powi_scalar(2).mean() - ev.entropy.mean().mul_scalar(0.005);
        let grads = loss.backward();
        model = adam.step(3e-4, model.clone(), grads);
        Ok(())
    })?;
    let mut gflops = |m: usize, k: usize, n: usize| -> anyhow::Result<f64> {
        let values: Vec<f32> = (0..m.max(n) * k).map(|_| rng.unit() as f32).collect();
        let (x, w) = (tensor2(&values[..m * k], m, k, &dev), tensor2(&values[..k * n], k, n, &dev));
        let ms = mean_ms(a.seconds, || {
            to_vec(x.clone().matmul(w.clone()))?;
            Ok(())
        })?;
        Ok(2.0 * (m * k * n) as f64 / (ms * 1e6))
    };
    let layer_gflops = gflops(a.batch_size, a.obs_len, c.hidden_units)?;
    let peak_gflops = gflops(1024, 1024, 1024)?;
    Ok(BenchNnRow {
        backend: format!("{kind:?}").to_lowercase(),
        inference_ms,
        train_step_ms,
        layer_gflops,
        peak_gflops,
    })
}

//! Tests that show learning, on the small testbed (`src/learn/train/testbed.rs`) and on
//! `paper-1`, with fixed seeds. Each prints its figures
//! (`cargo test --release --test integration learning:: -- --nocapture`).

use crate::support::scratch;
use lifters::env::Backend;
use lifters::env::ScriptedPolicy;
use lifters::learn::algo::bc::Bc;
use lifters::learn::algo::gail::Gail;
use lifters::learn::algo::ppo::{Ppo, Signal};
use lifters::learn::data::demos::Demos;
use lifters::learn::infer::eval::{ActorChoice, EvalReport, evaluate};
use lifters::learn::infer::policy::{Mode, Policy};
use lifters::learn::nn::device::{DEFAULT_CPU, cpu_device};
use lifters::learn::nn::model::{ActorCritic, NetworkConfig};
use lifters::learn::rollout::Collector;
use lifters::learn::train::testbed::one_bay;
use lifters::learn::train::{TrainOptions, checkpoints, read_metrics, train};
use lifters::sim::vecenv::CpuVecEnv;
use std::sync::Arc;

const EPISODE: u32 = 200;

/// The testbed as a TOML file, for runs that take a scenario path.
fn testbed_file(dir: &std::path::Path) -> String {
    let p = dir.join("one-bay.toml");
    std::fs::copy(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/one-bay.toml"), &p).unwrap();
    p.display().to_string()
}

fn eval(policy: ActorChoice, name: &str, seeds: u32) -> EvalReport {
    evaluate(&one_bay(EPISODE), policy, name, seeds, 100, 3000, Backend::Cpu, || {}).unwrap()
}

const PPO_YAML: &str = "
behaviors:
  Lifter:
    trainer_type: ppo
    hyperparameters:
      batch_size: 256
      buffer_size: 2048
      learning_rate: 1.0e-3
      beta: 1.0e-2
      epsilon: 0.2
      lambd: 0.95
      num_epoch: 3
      learning_rate_schedule: linear
    network_settings:
      hidden_units: 64
      num_layers: 2
    reward_signals:
      extrinsic:
        gamma: 0.99
    max_steps: 50000
    time_horizon: 64
    summary_freq: 8192
    checkpoint_interval: 20000
";

/// Options for training `yaml` (written to `dir/c.yaml`) on `scenario` with `factories`
/// factories, the run under `dir/run_id`.
fn options_in(dir: &std::path::Path, yaml: &str, scenario: &str, run_id: &str, factories: usize) -> TrainOptions {
    std::fs::write(dir.join("c.yaml"), yaml).unwrap();
    let mut o = TrainOptions::new(dir.join("c.yaml"), scenario, run_id);
    o.runs_dir = dir.to_path_buf();
    o.factories = factories;
    o
}

/// Trains `yaml` on the testbed with 16 factories, then evaluates the trained policy and
/// the random one on 4 seeds each, printing both.
fn train_and_evaluate(name: &str, yaml: &str) -> (lifters::learn::train::TrainReport, EvalReport, EvalReport) {
    let dir = scratch(&format!("learning-{name}"));
    let o = options_in(&dir, yaml, &testbed_file(&dir), name, 16);
    let r = train(&o).unwrap();
    let (policy, _) = lifters::learn::train::load_run_policy(&r.run_dir, &cpu_device(DEFAULT_CPU)).unwrap();
    let trained = eval(ActorChoice::Trained(&policy, Mode::Sample), name, 4);
    let random = eval(ActorChoice::Scripted(ScriptedPolicy::Random), "random", 4);
    println!(
        "{name} after {} decisions ({:.1} s): mean reward {:.2} ± {:.2}, bricks {:.1}; random: mean reward {:.2} ± {:.2}, bricks {:.1}",
        r.steps,
        r.seconds,
        trained.mean_reward.mean,
        trained.mean_reward.spread,
        trained.bricks_delivered.mean,
        random.mean_reward.mean,
        random.mean_reward.spread,
        random.bricks_delivered.mean
    );
    (r, trained, random)
}

#[test]
fn ppo_beats_the_random_policy() {
    let (r, trained, random) = train_and_evaluate("ppo", PPO_YAML);
    assert!(
        trained.mean_reward.mean > random.mean_reward.mean + 20.0
            && trained.bricks_delivered.mean > 10.0 * random.bricks_delivered.mean.max(1.0),
        "PPO {:.2} does not clearly beat random {:.2}",
        trained.mean_reward.mean,
        random.mean_reward.mean
    );
    let rows = read_metrics(&r.run_dir).unwrap();
    assert!(rows.len() >= 5 && rows.windows(2).all(|w| w[0].step < w[1].step), "metrics rows: {}", rows.len());
    let _ = std::fs::remove_dir_all(r.run_dir.parent().unwrap());
}

fn record(episodes: usize) -> Arc<Demos> {
    Arc::new(Demos::record(&one_bay(EPISODE), episodes, 0.0, |_| {}).unwrap())
}

/// BC on the paper's own scenario: demos recorded on `paper-1` (one lifter among
/// obstacles, heavy machinery, moving machines and humans), cloned, and evaluated there for
/// the first five minutes (3000 steps). The clone acts by sampling, as ML-Agents' inference
/// does by default: its greedy twin gets stuck against racks (2.8 bricks in this setup),
/// because the demonstrator's A* choices are not a function of the observation alone.
#[test]
fn bc_on_paper_1_reaches_half_of_the_demonstrators_bricks() {
    let s = lifters::sim::scenario::load("paper-1", 0).unwrap();
    let demos = Arc::new(Demos::record(&s, EPISODES_P1, 0.0, |_| {}).unwrap());
    let c = NetworkConfig::new(s.obs_len(), s.action_dim()).with_seed(1);
    let dev = cpu_device(DEFAULT_CPU).autodiff();
    let mut model = ActorCritic::new(&c, &dev).unwrap();
    let mut bc = Bc::new(&demos, 1e-3, 1.0, 0, 512, 1, 8192, 1, 1);
    let mut first = None;
    let mut last = 0.0;
    for _ in 0..UPDATES_P1 {
        let (m, loss) = bc.update(model, 0).unwrap();
        model = m;
        last = loss.unwrap();
        first.get_or_insert(last);
    }
    let policy = Policy::new(c, model);
    let run = |a: ActorChoice, name: &str| evaluate(&s, a, name, 5, 100, 3000, Backend::Cpu, || {}).unwrap();
    let trained = run(ActorChoice::Trained(&policy, Mode::Sample), "bc");
    let demo = run(ActorChoice::Scripted(ScriptedPolicy::Demonstrator), "demonstrator");
    println!(
        "paper-1 BC ({EPISODES_P1} episodes, {UPDATES_P1} updates) loss {:.3} → {:.3}; BC bricks {:.1} ± {:.1}, blocked steps {:.1}, vs demonstrator {:.1} ± {:.1}",
        first.unwrap(),
        last,
        trained.bricks_delivered.mean,
        trained.bricks_delivered.spread,
        trained.blocked_steps.mean,
        demo.bricks_delivered.mean,
        demo.bricks_delivered.spread
    );
    assert!(last < first.unwrap() * 0.6, "BC loss did not fall: {} → {last}", first.unwrap());
    assert!(
        trained.bricks_delivered.mean >= 0.5 * demo.bricks_delivered.mean,
        "BC {} < half of demonstrator {}",
        trained.bricks_delivered.mean,
        demo.bricks_delivered.mean
    );
}
const EPISODES_P1: usize = 4;
const UPDATES_P1: usize = 120;

/// The proposed model (Table 3: PPO + extrinsic + GAIL + BC + LSTM), small and short, on
/// the paper's own single-lifter factory: through `train` as a user runs it, with the
/// shipped model's choices (normalised inputs, constant BC, DAgger every update, unsafe
/// moves masked). On this seed it goes from ~0 bricks/lifter/5 min in its first summary
/// to ~16 after 82 k decisions (~13 s on 2 cores), colliding 4 times in 5 minutes (76
/// without the mask).
#[test]
fn the_proposed_model_learns_paper_1_from_demonstrations() {
    let dir = scratch("learning-proposed-p1");
    let s = lifters::sim::scenario::load("paper-1", 0).unwrap();
    let demo_path = dir.join("paper-1.demo");
    Demos::record(&s, EPISODES_P1, 0.0, |_| {}).unwrap().save(&demo_path).unwrap();
    let o =
        options_in(&dir, &PROPOSED_YAML.replace("DEMO", &demo_path.display().to_string()), "paper-1", "proposed", 16);
    let r = train(&o).unwrap();
    let rows = read_metrics(&r.run_dir).unwrap();
    let (first, last) = (rows[0].bricks_per_lifter_5min, rows[rows.len() - 1].bricks_per_lifter_5min);
    let (policy, _) = lifters::learn::train::load_run_policy(&r.run_dir, &cpu_device(DEFAULT_CPU)).unwrap();
    let run = |a: ActorChoice, name: &str| evaluate(&s, a, name, 3, 100, 3000, Backend::Cpu, || {}).unwrap();
    let trained = run(ActorChoice::Trained(&policy, Mode::Sample), "proposed");
    let demo = run(ActorChoice::Scripted(ScriptedPolicy::Demonstrator), "demonstrator");
    println!(
        "paper-1 proposed, {} decisions ({:.1} s): training bricks/lifter/5 min {first:.2} → {last:.2}; eval {:.1} ± {:.1} bricks, {:.0} contacts, {:.0} blocked steps; demonstrator {:.1}",
        r.steps,
        r.seconds,
        trained.bricks_delivered.mean,
        trained.bricks_delivered.spread,
        trained.contacts.mean,
        trained.blocked_steps.mean,
        demo.bricks_delivered.mean
    );
    assert!(first < 1.0 && last > 8.0 && last > 5.0 * first, "training bricks/lifter/5 min went {first} → {last}");
    assert!(
        trained.bricks_delivered.mean >= 0.5 * demo.bricks_delivered.mean,
        "proposed {} < half of the demonstrator's {}",
        trained.bricks_delivered.mean,
        demo.bricks_delivered.mean
    );
    assert!(
        trained.blocked_steps.mean <= 15.0,
        "masked, the proposed model is still blocked on {} steps",
        trained.blocked_steps.mean
    );
    let _ = std::fs::remove_dir_all(&dir);
}

const PROPOSED_YAML: &str = "
behaviors:
  Lifter:
    trainer_type: ppo
    hyperparameters:
      batch_size: 512
      buffer_size: 4096
      learning_rate: 1.0e-3
      num_epoch: 3
      learning_rate_schedule: constant
    network_settings:
      normalize: true
      mask_unsafe_moves: true
      hidden_units: 64
      num_layers: 2
      memory:
        memory_size: 32
        sequence_length: 16
    reward_signals:
      extrinsic:
        gamma: 0.99
      gail:
        strength: 0.01
        demo_path: DEMO
    behavioral_cloning:
      demo_path: DEMO
      strength: 0.5
      samples_per_update: 4096
      dagger_rounds: 100
    max_steps: 81920
    time_horizon: 64
    summary_freq: 8192
    checkpoint_interval: 81920
";

const SAC_YAML: &str = "
behaviors:
  Lifter:
    trainer_type: sac
    hyperparameters:
      batch_size: 256
      buffer_size: 50000
      learning_rate: 1.0e-3
      buffer_init_steps: 1000
      tau: 0.01
      steps_per_update: 16.0
      init_entcoef: 0.1
    network_settings:
      hidden_units: 64
      num_layers: 2
    reward_signals:
      extrinsic:
        gamma: 0.99
    max_steps: 60000
    summary_freq: 10000
    checkpoint_interval: 60000
";

#[test]
fn sac_improves_on_the_random_policy() {
    let (r, trained, random) = train_and_evaluate("sac", SAC_YAML);
    assert!(
        trained.mean_reward.mean > random.mean_reward.mean + 0.5,
        "SAC {:.2} vs random {:.2}",
        trained.mean_reward.mean,
        random.mean_reward.mean
    );
    let _ = std::fs::remove_dir_all(r.run_dir.parent().unwrap());
}

#[test]
fn the_gail_discriminator_separates_demos_from_random_pairs() {
    let demos = record(4);
    let s = one_bay(EPISODE);
    let dev = cpu_device(DEFAULT_CPU);
    let c = NetworkConfig::new(s.obs_len(), s.action_dim()).with_hidden_units(32).with_value_heads(2);
    let h = lifters::learn::train::config::TrainerConfig::parse(PPO_YAML, "t").unwrap().ppo().unwrap().clone();
    // An untrained policy is close to uniform: its pairs stand in for random ones.
    let mut ppo =
        Ppo::new(h, vec![Signal { name: "extrinsic", gamma: 0.99 }, Signal { name: "gail", gamma: 0.99 }], c, &dev, 2)
            .unwrap();
    let mut env = CpuVecEnv::new(&s, 16).unwrap();
    let mut col = Collector::new(&ppo.policy(), &mut env).unwrap();
    let mut ro = ppo.collect(&mut env, &mut col).unwrap();
    let mut gail = Gail::new(demos, 1.0, true, 1e-3, 64, 3, &dev);
    let first = gail.update(&ro, 256, 1).unwrap();
    let mut last = first;
    for _ in 0..29 {
        last = gail.update(&ro, 256, 1).unwrap();
    }
    gail.add_rewards(&mut ro, 1).unwrap();
    let mean_gail_reward =
        (0..ro.steps * ro.agents).map(|i| ro.rewards[i * 2 + 1] as f64).sum::<f64>() / (ro.steps * ro.agents) as f64;
    println!(
        "GAIL loss {:.3} → {:.3}, grad mag loss {:.3} → {:.3}; D(expert) {:.2}, D(policy) {:.2}; mean GAIL reward on policy pairs {:.3}",
        first.loss,
        last.loss,
        first.grad_mag_loss,
        last.grad_mag_loss,
        last.expert_estimate,
        last.policy_estimate,
        mean_gail_reward
    );
    assert!(last.loss < first.loss * 0.8, "discriminator loss did not fall: {} → {}", first.loss, last.loss);
    assert!(
        last.expert_estimate > last.policy_estimate + 0.3,
        "D(expert) {} vs D(policy) {}",
        last.expert_estimate,
        last.policy_estimate
    );
    // The reward is −log(1 − D) (strength 1 here): policy pairs, which D scores low, must
    // earn less than a pair scored like the experts would.
    let expert_pair_reward = -(1.0 - last.expert_estimate as f64).ln();
    assert!(
        mean_gail_reward.is_finite() && mean_gail_reward < expert_pair_reward,
        "GAIL reward on policy pairs {mean_gail_reward} vs {expert_pair_reward} at D(expert)"
    );
}

#[test]
fn a_checkpoint_round_trip_gives_identical_action_probabilities() {
    let s = one_bay(EPISODE);
    let dev = cpu_device(DEFAULT_CPU);
    let c = NetworkConfig::new(s.obs_len(), s.action_dim()).with_normalize(true).with_seed(5);
    let mut model = ActorCritic::new(&c, &dev.clone().autodiff()).unwrap();
    let mut env = CpuVecEnv::new(&s, 4).unwrap();
    let obs = lifters::sim::vecenv::VecEnv::observations(&mut env).unwrap().to_vec();
    model.normalizer = model.normalizer.update(&obs, c.obs_len).unwrap();
    let policy = Policy::new(c.clone(), model);
    let bytes = policy.to_bytes("one-bay").unwrap();
    let (loaded, scenario) = Policy::from_bytes(&bytes, "policy", &dev).unwrap();
    assert_eq!(scenario, "one-bay");
    let probs = |p: &Policy| {
        lifters::learn::nn::model::probabilities(
            p.model.policy_out(lifters::learn::nn::tensor::tensor2(&obs, 4, c.obs_len, &dev), None).0,
        )
        .unwrap()
    };
    let (a, b) = (probs(&policy), probs(&loaded));
    assert_eq!(a, b, "probabilities differ after the round trip");
    // A freshly built network (other seed) is different, so the test can fail.
    let other = Policy::new(c.clone().with_seed(6), ActorCritic::new(&c.clone().with_seed(6), &dev).unwrap());
    assert_ne!(a, probs(&other));
}

/// Memory with sequences of one step is a legal config (ML-Agents accepts it), so it must
/// train: each step replays from its own stored memory.
#[test]
fn a_recurrent_policy_trains_with_sequences_of_one_step() {
    let dir = scratch("learning-seq1");
    let yaml = PPO_YAML.replace("max_steps: 50000", "max_steps: 4096").replace(
        "hidden_units: 64",
        "hidden_units: 16\n      memory:\n        memory_size: 16\n        sequence_length: 1",
    );
    let o = options_in(&dir, &yaml, &testbed_file(&dir), "s", 4);
    let r = train(&o).unwrap();
    assert_eq!(r.steps, 4096);
    assert!(r.last_row.unwrap().policy_loss.is_finite());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resume_continues_the_step_count_and_the_metrics() {
    let dir = scratch("learning-resume");
    let yaml = PPO_YAML
        .replace("max_steps: 50000", "max_steps: 16384")
        .replace("summary_freq: 8192", "summary_freq: 2048")
        .replace("checkpoint_interval: 20000", "checkpoint_interval: 4096");
    let mut o = options_in(&dir, &yaml, &testbed_file(&dir), "r", 8);
    o.stop_after_updates = Some(3);
    let first = train(&o).unwrap();
    assert!(first.interrupted && first.steps == 3 * 2048, "stopped at {}", first.steps);
    let rows_before = read_metrics(&first.run_dir).unwrap();
    assert_eq!(rows_before.last().unwrap().step, 6144);
    // Without --resume the run directory is refused.
    o.stop_after_updates = None;
    let e = train(&o).unwrap_err().to_string();
    assert!(e.ends_with("already exists; resume it or choose another run id"), "{e}");
    o.resume = true;
    let second = train(&o).unwrap();
    assert_eq!(second.steps, 16384);
    assert_eq!(second.updates, 8);
    let rows = read_metrics(&second.run_dir).unwrap();
    let steps: Vec<u64> = rows.iter().map(|r| r.step).collect();
    assert_eq!(steps, (1..=8).map(|k| k * 2048).collect::<Vec<_>>());
    let csv = |r: &[lifters::learn::train::MetricsRow]| r.iter().map(|x| x.csv()).collect::<Vec<_>>();
    assert_eq!(csv(&rows[..3]), csv(&rows_before), "rows before the interruption changed");
    assert!(rows[3].wall_seconds >= rows[2].wall_seconds, "wall time restarted");
    assert!(second.run_dir.join("policy.bin").exists());
    // TensorBoard: one event file per process, whose rows are the metrics rows each wrote.
    use lifters::learn::train::tensorboard::{event_files, read_events};
    let files = event_files(&second.run_dir).unwrap();
    assert_eq!(files.len(), 2, "{files:?}");
    let resumed = read_events(&files[1]).unwrap();
    let start = resumed.iter().find(|e| e.session_log.is_some()).expect("the resumed file starts a session");
    assert_eq!(
        (start.step, start.session_log.as_ref().unwrap().status),
        (6145, lifters::learn::train::tensorboard::SESSION_START)
    );
    let mut seen = vec![];
    for f in &files {
        for e in read_events(f).unwrap().into_iter().filter(|e| e.summary.is_some()) {
            let row = rows.iter().find(|r| r.step as i64 == e.step).expect("an event at a metrics step");
            let value = |tag: &str| {
                e.summary.as_ref().unwrap().value.iter().find(|v| v.tag == tag).and_then(|v| v.simple_value)
            };
            assert_eq!(value("Losses/Policy Loss"), Some(row.policy_loss as f32), "step {}", e.step);
            assert_eq!(value("Policy/Entropy"), Some(row.entropy as f32), "step {}", e.step);
            seen.push(e.step as u64);
        }
    }
    assert_eq!(seen, steps, "the events' steps");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_nan_loss_stops_the_run_naming_the_loss_and_keeps_the_good_checkpoint() {
    let dir = scratch("learning-nan");
    let yaml = PPO_YAML
        .replace("max_steps: 50000", "max_steps: 16384")
        .replace("checkpoint_interval: 20000", "checkpoint_interval: 2048");
    let mut o = options_in(&dir, &yaml, &testbed_file(&dir), "n", 8);
    o.poison_update = Some(3);
    let e = train(&o).unwrap_err().to_string();
    assert!(e.contains("policy loss became NaN") && e.contains("step-000000004096.ckpt"), "{e}");
    let kept = checkpoints(&dir.join("n")).unwrap();
    assert_eq!(kept.last().unwrap().file_name().unwrap().to_str().unwrap(), "step-000000004096.ckpt");
    let _ = std::fs::remove_dir_all(&dir);
}

//! Demonstrations with recovery states: noisy recording and DAgger labels are the scripted
//! demonstrator's own choices at the recorded states, checked by replaying the recorded
//! episodes and asking a fresh demonstrator along the way.

use lifters::demonstrator::Demonstrator;
use lifters::learn::algo::dagger::Labeller;
use lifters::learn::algo::ppo::{Ppo, PpoHyper, Signal};
use lifters::learn::algo::schedule::Schedule;
use lifters::learn::data::demos::Demos;
use lifters::learn::nn::device::{DEFAULT_CPU, cpu_device};
use lifters::learn::nn::model::NetworkConfig;
use lifters::learn::rollout::Collector;
use lifters::learn::train::config::TrainerConfig;
use lifters::sim::scenario::load;
use lifters::sim::vecenv::{Actions, CpuVecEnv, VecEnv};

#[test]
fn noisy_recordings_label_each_state_with_the_demonstrators_own_move() {
    let s = load("paper-4", 3).unwrap();
    let (demos, executed) = Demos::recording(&s, 2, 0.3, |_| {}).unwrap();
    let (n, steps) = (s.lifters(), demos.steps);
    assert_eq!(demos.noise, 0.3);
    // The episodes again, with the moves that were executed; a fresh demonstrator asked
    // at every state must choose what was recorded.
    let mut env = CpuVecEnv::new(&s, 2).unwrap();
    let mut demo = Demonstrator::new(&s, 2);
    let mut moves = vec![0u32; 2 * n];
    let (mut noisy, mut checked) = (0, 0);
    for t in 0..steps {
        demo.act(&s, env.world().unwrap(), &mut moves);
        let mut step = vec![0u32; 2 * n];
        for a in 0..2 * n {
            let i = a * steps + t;
            assert_eq!(
                moves[a], demos.actions[i],
                "decision {t}, lifter {a}: recorded {} but the demonstrator chooses {}",
                demos.actions[i], moves[a]
            );
            let o = &demos.obs[i * demos.obs_len..(i + 1) * demos.obs_len];
            assert_eq!(
                o,
                &env.observations().unwrap()[a * demos.obs_len..(a + 1) * demos.obs_len],
                "decision {t}, lifter {a}: observation"
            );
            step[a] = executed[i];
            noisy += (executed[i] != demos.actions[i]) as usize;
            checked += 1;
        }
        env.step(Actions::Discrete(&step)).unwrap();
    }
    // About 30 % of decisions drew a random move, three in four of them another one.
    let share = noisy as f64 / checked as f64;
    assert!((0.15..0.3).contains(&share), "{noisy} of {checked} decisions executed another move");
    // A noise-free recording executes what it records.
    let (clean, executed) = Demos::recording(&s, 1, 0.0, |_| {}).unwrap();
    assert_eq!(clean.actions, executed);
}

#[test]
fn dagger_labels_are_the_demonstrators_moves_in_the_learners_states() {
    let s = load("paper-4", 5).unwrap();
    let factories = 3;
    let mut env = CpuVecEnv::new(&s, factories).unwrap();
    let hyper = PpoHyper {
        batch_size: 64,
        buffer_size: 40 * factories * s.lifters(),
        learning_rate: 3e-4,
        learning_rate_schedule: Schedule::Linear,
        beta: 5e-3,
        beta_schedule: Schedule::Linear,
        epsilon: 0.2,
        epsilon_schedule: Schedule::Linear,
        lambd: 0.95,
        num_epoch: 1,
    };
    let network = NetworkConfig::new(s.obs_len(), s.action_dim());
    let signals = vec![Signal { name: "extrinsic", gamma: 0.99 }];
    let mut ppo = Ppo::new(hyper, signals, network, &cpu_device(DEFAULT_CPU), 7).unwrap();
    let mut col = Collector::new(&ppo.policy(), &mut env).unwrap();
    let mut labeller = Labeller::new(&env);
    let ro = ppo.collect_seeing(&mut env, &mut col, Some(&mut |w| labeller.label(w))).unwrap();
    let (labels, _) = labeller.take();
    let n = factories * s.lifters();
    assert_eq!(labels.len(), ro.steps * n);
    // Replay the learner's moves; a fresh demonstrator must label every state alike.
    let mut replay = CpuVecEnv::new(&s, factories).unwrap();
    let mut demo = Demonstrator::new(&s, factories);
    let mut moves = vec![0u32; n];
    let mut differ = 0;
    for t in 0..ro.steps {
        demo.act(&s, replay.world().unwrap(), &mut moves);
        assert_eq!(&moves[..], &labels[t * n..(t + 1) * n], "decision {t}: labels");
        differ += moves.iter().zip(&ro.actions[t * n..(t + 1) * n]).filter(|(a, b)| a != b).count();
        replay.step(Actions::Discrete(&ro.actions[t * n..(t + 1) * n])).unwrap();
    }
    // An untrained learner rarely moves as the demonstrator would: the labels teach.
    assert!(differ > ro.steps * n / 2, "{differ} of {} labels differ from the learner's moves", ro.steps * n);
}

#[test]
fn a_dagger_setting_without_demonstrations_is_refused_naming_the_field() {
    let yaml = "behaviors:\n  L:\n    trainer_type: ppo\n    behavioral_cloning:\n      dagger_rounds: 5\n";
    let e = TrainerConfig::parse(yaml, "c.yaml").unwrap_err().to_string();
    assert!(e.contains("demo_path") && !e.contains('\n'), "{e}");
}

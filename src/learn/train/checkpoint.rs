//! The checkpoint format: a sectioned binary file (`binfile`) holding the loop's state as
//! JSON, every network and every optimizer's moments, so that `--resume` continues the
//! run as if it had not stopped.

use super::Learner;
use crate::learn::algo::sac::{Temperature, TwinQ};
use crate::learn::data::binfile::{read_sections, write_atomic, write_sections};
use crate::learn::infer::policy::{load_module, module_bytes};
use crate::learn::nn::adam::{Adam, AdamConfig, AdamState};
use crate::learn::nn::model::{ActorCritic, NetworkConfig, from_json_with_network_defaults};
use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub(super) const CKPT_MAGIC: &[u8; 8] = b"LFTRCKPT";
pub(super) const CKPT_VERSION: u32 = 1;

/// What the checkpoint's `state` section holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(super) struct TrainState {
    pub(super) step: u64,
    pub(super) updates: u64,
    pub(super) wall_seconds: f64,
    pub(super) next_summary: u64,
    pub(super) next_checkpoint: u64,
    pub(super) rngs: Vec<u64>,
    pub(super) sac_update_credit: f64,
    pub(super) network: NetworkConfig,
}

/// The section called `name` of a checkpoint read by `read_sections`.
pub(super) fn section<'a>(sections: &'a [(String, Vec<u8>)], name: &str, what: &str) -> anyhow::Result<&'a [u8]> {
    sections
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, b)| b.as_slice())
        .ok_or_else(|| anyhow::anyhow!("{what} has no `{name}` section"))
}

pub(super) fn checkpoint_bytes(learner: &Learner, state: &TrainState) -> anyhow::Result<Vec<u8>> {
    let mut sections: Vec<(&str, Vec<u8>)> = vec![("state", serde_json::to_vec(state)?)];
    match learner {
        Learner::Ppo { ppo, gail, bc, curiosity, .. } => {
            sections.push(("policy", module_bytes(&ppo.model)?));
            sections.push(("policy_adam", ppo.optim.state()?.to_bytes()));
            if let Some(g) = gail {
                sections.push(("gail_disc", module_bytes(&g.disc)?));
                sections.push(("gail_adam", g.optim.state()?.to_bytes()));
            }
            if let Some(b) = bc {
                sections.push(("bc_adam", b.optim.state()?.to_bytes()));
            }
            if let Some(c) = curiosity {
                sections.push(("curiosity_icm", module_bytes(&c.model)?));
                sections.push(("curiosity_adam", c.optim.state()?.to_bytes()));
            }
        }
        Learner::Sac(s) => {
            sections.push(("policy", module_bytes(&s.actor)?));
            sections.push(("policy_adam", s.actor_optim.state()?.to_bytes()));
            sections.push(("sac_critics", module_bytes(&s.critics)?));
            sections.push(("sac_targets", module_bytes(&s.targets)?));
            sections.push(("sac_temperature", module_bytes(&s.temperature)?));
            sections.push(("sac_critic_adam", s.critic_optim.state()?.to_bytes()));
            sections.push(("sac_alpha_adam", s.alpha_optim.state()?.to_bytes()));
        }
    }
    Ok(write_sections(CKPT_MAGIC, CKPT_VERSION, &sections))
}

/// Equal but for the initialisation seed.
fn same_shape(a: &NetworkConfig, b: &NetworkConfig) -> bool {
    NetworkConfig { seed: 0, ..a.clone() } == NetworkConfig { seed: 0, ..b.clone() }
}

/// Whether `bytes` are a whole checkpoint of this version (sections, checksum, state),
/// without building the networks it holds.
pub(super) fn check(bytes: &[u8], path: &std::path::Path) -> anyhow::Result<()> {
    let what = format!("checkpoint {}", path.display());
    let sections = read_sections(bytes, CKPT_MAGIC, CKPT_VERSION, &what)?;
    from_json_with_network_defaults::<TrainState>(section(&sections, "state", &what)?)
        .with_context(|| format!("{what}: bad state section"))?;
    Ok(())
}

pub(super) fn restore(learner: &mut Learner, bytes: &[u8], what: &str) -> anyhow::Result<TrainState> {
    let sections = read_sections(bytes, CKPT_MAGIC, CKPT_VERSION, what)?;
    let get = |name: &str| section(&sections, name, what);
    let state: TrainState =
        from_json_with_network_defaults(get("state")?).with_context(|| format!("{what}: bad state section"))?;
    let adam = |name: &str, config: AdamConfig, device: &burn::prelude::Device| -> anyhow::Result<Adam> {
        Ok(Adam::load(config, &AdamState::from_bytes(get(name)?, what)?, device))
    };
    // Random streams by position: PPO, GAIL, BC, curiosity (SAC: its own).
    let rng = |k: usize| {
        state.rngs.get(k).copied().ok_or_else(|| anyhow::anyhow!("{what}: its state records no random stream {k}"))
    };
    match learner {
        Learner::Ppo { ppo, gail, bc, curiosity, .. } => {
            anyhow::ensure!(
                same_shape(&state.network, &ppo.network),
                "{what} holds a network of another shape than this config builds"
            );
            let fresh = ActorCritic::new(&ppo.network, &ppo.device)?;
            ppo.model = load_module(fresh, get("policy")?, what)?;
            ppo.optim = adam("policy_adam", ppo.optim.config, &ppo.device)?;
            ppo.rng.state = rng(0)?;
            if let Some(g) = gail {
                g.disc = load_module(g.disc.clone(), get("gail_disc")?, what)?;
                g.optim = adam("gail_adam", g.optim.config, &g.device)?;
                g.rng.state = rng(1)?;
            }
            if let Some(b) = bc {
                let device = ppo.device.clone();
                b.optim = adam("bc_adam", b.optim.config, &device)?;
                b.rng.state = rng(2)?;
            }
            if let Some(c) = curiosity {
                c.model = load_module(c.model.clone(), get("curiosity_icm")?, what)?;
                c.optim = adam("curiosity_adam", c.optim.config, &c.device)?;
                c.rng.state = rng(3)?;
                c.mark_trained();
            }
        }
        Learner::Sac(s) => {
            anyhow::ensure!(
                same_shape(&state.network, &s.network),
                "{what} holds a network of another shape than this config builds"
            );
            let fresh = ActorCritic::new(&s.network, &s.device)?;
            s.actor = load_module(fresh, get("policy")?, what)?;
            s.critics = load_module::<TwinQ>(s.critics.clone(), get("sac_critics")?, what)?;
            s.targets = load_module::<TwinQ>(s.targets.clone(), get("sac_targets")?, what)?;
            s.temperature = load_module::<Temperature>(s.temperature.clone(), get("sac_temperature")?, what)?;
            s.actor_optim = adam("policy_adam", s.actor_optim.config, &s.device)?;
            s.critic_optim = adam("sac_critic_adam", s.critic_optim.config, &s.device)?;
            s.alpha_optim = adam("sac_alpha_adam", s.alpha_optim.config, &s.device)?;
            s.rng.state = rng(0)?;
            s.update_credit = state.sac_update_credit;
        }
    }
    Ok(state)
}

/// Checkpoint files of a run, oldest first.
pub fn checkpoints(run_dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let dir = run_dir.join("checkpoints");
    if !dir.exists() {
        return Ok(vec![]);
    }
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "ckpt"))
        .collect();
    v.sort();
    Ok(v)
}

pub(super) fn save_checkpoint(
    learner: &Learner,
    state: &mut TrainState,
    run_dir: &Path,
    keep: usize,
) -> anyhow::Result<()> {
    state.rngs = match learner {
        Learner::Ppo { ppo, gail, bc, curiosity, .. } => vec![
            ppo.rng.state,
            gail.as_ref().map_or(0, |g| g.rng.state),
            bc.as_ref().map_or(0, |b| b.rng.state),
            curiosity.as_ref().map_or(0, |c| c.rng.state),
        ],
        Learner::Sac(s) => vec![s.rng.state],
    };
    if let Learner::Sac(s) = learner {
        state.sac_update_credit = s.update_credit;
    }
    let path = run_dir.join("checkpoints").join(format!("step-{:012}.ckpt", state.step));
    write_atomic(&path, &checkpoint_bytes(learner, state)?)?;
    let all = checkpoints(run_dir)?;
    if all.len() > keep {
        for old in &all[..all.len() - keep] {
            std::fs::remove_file(old).with_context(|| format!("removing old checkpoint {}", old.display()))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::build;
    use super::*;
    use crate::learn::infer::policy::Policy;
    use crate::learn::nn::device::{DEFAULT_CPU, cpu_device};
    use crate::learn::rollout::Collector;
    use crate::learn::train::config::TrainerConfig;
    use crate::learn::train::testbed::one_bay;
    use crate::sim::vecenv::{CpuVecEnv, VecEnv};

    fn probs(p: &Policy, obs: &[f32]) -> Vec<f32> {
        let n = obs.len() / p.config.obs_len;
        crate::learn::nn::model::probabilities(
            p.model.policy_out(crate::learn::nn::tensor::tensor2(obs, n, p.config.obs_len, &p.device), None).0,
        )
        .unwrap()
    }

    /// One more PPO (+ GAIL + BC) update on `ro`, with every random stream at the state the
    /// test's checkpoint records.
    fn one_more_update(l: &mut Learner, mut ro: crate::learn::rollout::Rollout) {
        let Learner::Ppo { ppo, gail, bc, .. } = l else { unreachable!("a PPO learner") };
        ppo.rng.state = 11;
        if let Some(g) = gail.as_mut() {
            g.rng.state = 12;
            g.add_rewards(&mut ro, 1).unwrap();
            g.update(&ro, 64, 1).unwrap();
        }
        ppo.update(&ro, 0.5).unwrap();
        if let Some(b) = bc.as_mut() {
            b.rng.state = 13;
            ppo.model = b.update(ppo.model.clone(), 0).unwrap().0;
        }
    }

    /// Over 80 lines: the three trainer configs are written out inline, so the test shows
    /// exactly what it restores.
    #[test]
    fn a_training_checkpoint_restores_the_policy_and_its_optimizer_exactly() {
        let s = one_bay(50);
        let dev = cpu_device(DEFAULT_CPU);
        let demo_path = std::env::temp_dir().join(format!("lifters-ckpt-demo-{}.demo", std::process::id()));
        crate::learn::data::demos::Demos::record(&s, 1, 0.0, |_| {}).unwrap().save(&demo_path).unwrap();
        let with_gail_and_bc = format!(
            "behaviors:\n  L:\n    trainer_type: ppo\n    hyperparameters:\n      batch_size: 64\n      buffer_size: 128\n      num_epoch: 1\n    network_settings:\n      hidden_units: 16\n    reward_signals:\n      extrinsic:\n        gamma: 0.99\n      gail:\n        demo_path: {0}\n        strength: 0.5\n    behavioral_cloning:\n      demo_path: {0}\n      strength: 0.5\n      samples_per_update: 128\n",
            demo_path.display()
        );
        for yaml in [
            "behaviors:\n  L:\n    trainer_type: ppo\n    hyperparameters:\n      batch_size: 64\n      buffer_size: 128\n      num_epoch: 1\n    network_settings:\n      hidden_units: 16\n      normalize: true\n",
            with_gail_and_bc.as_str(),
            "behaviors:\n  L:\n    trainer_type: sac\n    hyperparameters:\n      batch_size: 32\n      buffer_size: 1000\n      steps_per_update: 4\n    network_settings:\n      hidden_units: 16\n",
        ] {
            let cfg = TrainerConfig::parse(yaml, "t").unwrap();
            let mut a = build(&cfg, &s, &dev, 1).unwrap();
            let mut env = CpuVecEnv::new(&s, 4).unwrap();
            let mut col = Collector::new(&a.policy(), &mut env).unwrap();
            match &mut a {
                Learner::Ppo { ppo, .. } => {
                    let ro = ppo.collect(&mut env, &mut col).unwrap();
                    ppo.update_normalizer(&ro.obs).unwrap();
                    // Every optimizer (PPO's, GAIL's, BC's) then has moments to restore.
                    one_more_update(&mut a, ro);
                }
                Learner::Sac(sac) => {
                    sac.run(&mut env, &mut col, 40, 0.0).unwrap();
                }
            }
            let state = TrainState {
                step: 7,
                updates: 1,
                wall_seconds: 1.5,
                next_summary: 9,
                next_checkpoint: 9,
                rngs: vec![11, 12, 13],
                sac_update_credit: 2.0,
                network: a.policy().config,
            };
            let bytes = checkpoint_bytes(&a, &state).unwrap();
            // A learner built from another seed becomes the checkpointed one.
            let mut b = build(&cfg, &s, &dev, 99).unwrap();
            let obs = env.observations().unwrap().to_vec();
            assert_ne!(probs(&a.policy(), &obs), probs(&b.policy(), &obs), "{yaml}");
            let back = restore(&mut b, &bytes, "ckpt").unwrap();
            assert_eq!((back.step, back.updates), (7, 1));
            assert_eq!(probs(&a.policy(), &obs), probs(&b.policy(), &obs), "{yaml}");
            match (&a, &b) {
                (Learner::Ppo { ppo: x, .. }, Learner::Ppo { ppo: y, .. }) => {
                    assert!(x.optim.steps > 0);
                    assert_eq!(x.optim.state().unwrap(), y.optim.state().unwrap());
                    assert_eq!(y.rng.state, 11);
                }
                (Learner::Sac(x), Learner::Sac(y)) => {
                    assert!(x.critic_optim.steps > 0);
                    assert_eq!(x.critic_optim.state().unwrap(), y.critic_optim.state().unwrap());
                    assert_eq!(y.update_credit, 2.0);
                }
                _ => unreachable!(),
            }
            if let Learner::Ppo { ppo, .. } = &mut a {
                // Both learners take one more identical update: equal probabilities after it
                // mean every optimizer's moments (and GAIL's discriminator) came back
                // attached to the right parameters, not merely that they serialised.
                let ro = ppo.collect(&mut env, &mut col).unwrap();
                one_more_update(&mut a, ro.clone());
                one_more_update(&mut b, ro);
                assert_eq!(probs(&a.policy(), &obs), probs(&b.policy(), &obs), "after one more update: {yaml}");
                if let (Learner::Ppo { gail: Some(x), .. }, Learner::Ppo { gail: Some(y), .. }) = (&a, &b) {
                    assert!(
                        module_bytes(&x.disc).unwrap() == module_bytes(&y.disc).unwrap(),
                        "GAIL's discriminator after one more update differs"
                    );
                }
            }
            let mut damaged = bytes.clone();
            let k = damaged.len() / 2;
            damaged[k] ^= 1;
            let e = restore(&mut b, &damaged, "ckpt").expect_err("a damaged checkpoint is refused").to_string();
            assert!(e.contains("corrupted"), "{e}");
        }
        let _ = std::fs::remove_file(&demo_path);
    }
}

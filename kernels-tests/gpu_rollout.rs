//! `--backend gpu`'s PPO rollout on the device (`learn::algo::ppo::gpu_collect`),
//! checked against the host: observations copied on the device, actions sampled on the
//! device and executed by the simulator (with a CPU twin stepped on the same actions),
//! the sampling distribution, a whole rollout and a short training run.
//!
//! One test function, so that burn's kernel compilation (most of a minute per process
//! on lavapipe) is paid once. Without a GPU adapter it prints "skipped" and passes;
//! `LIFTERS_REQUIRE_GPU=1` (CI, on lavapipe) turns that into a failure.

use crate::support::{compare, or_skip};
use burn::prelude::*;
use lifters::env::Backend;
use lifters::gpu::{GpuContext, GpuOptions, GpuVecEnv};
use lifters::learn::algo::ppo::gpu_collect::{self, SampledActions};
use lifters::learn::algo::ppo::{Ppo, PpoHyper, Signal};
use lifters::learn::algo::schedule::Schedule;
use lifters::learn::infer::eval::{ActorChoice, evaluate};
use lifters::learn::infer::policy::{Mode, Policy};
use lifters::learn::nn::device::{DEFAULT_CPU, cpu_device};
use lifters::learn::nn::lstm::lstm_sequence;
use lifters::learn::nn::model::{ActorCritic, NetworkConfig, mask_rows, probabilities};
use lifters::learn::nn::tensor::{tensor2, to_vec};
use lifters::learn::rollout::{Collector, Rollout};
use lifters::learn::train::testbed::one_bay;
use lifters::learn::train::{TrainOptions, read_metrics, train};
use lifters::sim::scenario::{ActionKind, Scenario, ScenarioConfig};
use lifters::sim::state::Field;
use lifters::sim::vecenv::{Actions, CpuVecEnv, VecEnv};
use std::sync::Arc;
use std::time::Instant;

/// The process's GPU context and burn's device on it, or `None` ("skipped").
fn gpu(test: &str) -> Option<(Arc<GpuContext>, Device)> {
    let r = lifters::env::gpu_context().and_then(|c| Ok((c, lifters::learn::nn::device::device(Backend::Gpu)?)));
    or_skip(test, r.map_err(|e| format!("{e:#}")))
}

fn ints(t: Tensor<2, Int>) -> Vec<u32> {
    t.into_data().iter::<i64>().map(|a| a as u32).collect()
}

/// Four lifters, episodes of `max_steps` steps (a few decisions, so that some end inside
/// a rollout).
fn paper4(max_steps: u32) -> Scenario {
    let mut cfg = ScenarioConfig::builtin("paper-4", 3).unwrap().unwrap();
    cfg.max_steps = max_steps;
    Scenario::compile(cfg, 3).unwrap()
}

/// Six factories in two chunks, so that the copies gather several buffers.
fn six_factories(ctx: &Arc<GpuContext>, s: &Scenario) -> GpuVecEnv {
    let env =
        GpuVecEnv::with_context(ctx.clone(), s, 6, GpuOptions { max_chunk_factories: Some(4), ..Default::default() })
            .unwrap();
    assert_eq!(env.chunks().len(), 2);
    env
}

const TEST: &str = "the_ppo_rollout_stays_on_the_device";

/// Long on purpose: one test function pays burn's kernel compilation once (see the
/// module docs); its parts are the sections below, in order.
#[test]
#[allow(clippy::too_many_lines)] // one test, so that burn's kernel compilation is paid once
fn the_ppo_rollout_stays_on_the_device() {
    let Some((ctx, device)) = gpu(TEST) else { return };
    println!("{TEST}: on {}", ctx.describe());
    let started = Instant::now();
    let s = paper4(10);
    let mut env = six_factories(&ctx, &s);
    let (n, ol, ad) = (6 * s.lifters(), s.obs_len(), s.action_dim());
    let c = NetworkConfig::new(ol, ad).with_hidden_units(16).with_seed(3);
    let policy = Policy::new(c.clone(), ActorCritic::new(&c, &device).unwrap());
    device.seed(11);

    // Observations copied on the device are the simulator's, bit for bit; actions
    // sampled on the device are in range and are what the simulator ran: its state
    // matches a CPU twin stepped with them (through two episode resets).
    let mut twin = CpuVecEnv::from_world(&s, env.world().unwrap().clone()).unwrap();
    for t in 0..20 {
        let obs = gpu_collect::observations(&env, &device).unwrap();
        let copied = to_vec(obs.clone()).unwrap();
        let host = env.observations().unwrap();
        assert_eq!(copied.len(), n * ol);
        assert!(
            copied.iter().zip(host).all(|(a, b)| a.to_bits() == b.to_bits()),
            "step {t}: the observation tensor differs from the simulator's observations"
        );
        let (out, _, _) = policy.model.step(obs, None);
        let sampled = gpu_collect::sample(&policy, out);
        gpu_collect::step(&mut env, &sampled.actions).unwrap();
        let SampledActions::Discrete(a) = sampled.actions else { panic!("discrete actions expected") };
        let a = ints(a);
        assert!(a.len() == n && a.iter().all(|&x| (x as usize) < ad), "step {t}: sampled actions out of range: {a:?}");
        twin.step(Actions::Discrete(&a)).unwrap();
        let g = env.world().unwrap();
        assert_eq!(g.actions, a, "step {t}: the simulator ran other actions than the ones sampled");
        compare(&s, twin.world().unwrap(), g, Field::ALL, &format!("step {t}")).unwrap_or_else(|e| panic!("{e}"));
    }
    println!("{TEST}: 20 device steps checked against the CPU twin ({:.1} s)", started.elapsed().as_secs_f64());

    // The device sampler follows the policy's distribution: logits that differ per agent
    // and are far from uniform (an untrained policy's are nearly equal), 100 draws for
    // each of the 24 agents, counts per action within 5 standard deviations of the
    // expected counts; each draw's log-probability is that of its action.
    let skewed: Vec<f32> = (0..n * ad).map(|k| ((k / ad * 7 + k % ad * 3) % 5) as f32 * 1.5 - 3.0).collect();
    let logits = tensor2(&skewed, n, ad, &device);
    let probs = probabilities(logits.clone()).unwrap();
    let draws = 100;
    let mut counts = vec![0f64; ad];
    for k in 0..draws {
        let sampled = gpu_collect::sample(&policy, logits.clone());
        let SampledActions::Discrete(a) = sampled.actions else { unreachable!() };
        let a = ints(a);
        if k == 0 {
            let logp = to_vec(sampled.logp).unwrap();
            for i in 0..n {
                let want = probs[i * ad + a[i] as usize].max(1e-12).ln();
                assert!(
                    (logp[i] - want).abs() < 1e-4,
                    "agent {i}: log-probability {} of action {}, want {want}",
                    logp[i],
                    a[i]
                );
            }
        }
        for &x in &a {
            counts[x as usize] += 1.0;
        }
    }
    let mut chi2 = 0.0;
    for j in 0..ad {
        let expected: f64 = (0..n).map(|i| probs[i * ad + j] as f64).sum::<f64>() * draws as f64;
        let var: f64 =
            (0..n).map(|i| (probs[i * ad + j] as f64) * (1.0 - probs[i * ad + j] as f64)).sum::<f64>() * draws as f64;
        assert!(
            (counts[j] - expected).abs() <= 5.0 * var.sqrt() + 1.0,
            "action {j}: drawn {} times, expected {expected:.1} ± {:.1}",
            counts[j],
            var.sqrt()
        );
        chi2 += (counts[j] - expected).powi(2) / var.max(1e-9);
    }
    let max_p = probs.iter().cloned().fold(0f32, f32::max);
    println!("{TEST}: {} draws, largest probability {max_p:.2}, Σ(O−E)²/V = {chi2:.1} over {ad} actions", draws * n);
    assert!(
        max_p > 0.5,
        "the sharpened policy is still close to uniform (largest probability {max_p}): the check above would not tell samplers apart"
    );

    // A whole PPO rollout through the device loop: the same observations, rewards and
    // episode ends as the CPU twin fed its actions, log-probabilities and values that
    // are the policy's for those observations and actions, and a finite update. The
    // observations stay on the device, and an update that gathers its minibatches there
    // is the update of the same rollout read back to the host. Here the device may hold
    // only five steps' observations in one tensor, as a rollout larger than one storage
    // binding: they are three tensors, of 5, 5 and 2 steps.
    let hyper = PpoHyper {
        batch_size: 96,
        buffer_size: 12 * n,
        learning_rate: 1e-3,
        learning_rate_schedule: Schedule::Linear,
        beta: 1e-2,
        beta_schedule: Schedule::Linear,
        epsilon: 0.2,
        epsilon_schedule: Schedule::Linear,
        lambd: 0.95,
        num_epoch: 1,
    };
    let signals = || vec![Signal { name: "extrinsic", gamma: 0.99 }];
    let mut ppo = Ppo::new(hyper.clone(), signals(), c.clone(), &device, 4).unwrap();
    let mut host_ppo = Ppo::new(hyper, signals(), c.clone(), &device, 4).unwrap();
    // Cuts inside the 12-step rollout, so that the device's GAE meets them too.
    (ppo.time_horizon, host_ppo.time_horizon) = (5, 5);
    let binding = ctx.largest_binding();
    assert!(
        ppo.limits.largest_tensor <= binding && ppo.limits.largest_tensor + 256 > binding,
        "burn's largest tensor ({} bytes) is not the device's largest binding ({binding})",
        ppo.limits.largest_tensor
    );
    // The device's memory, which a whole rollout is checked against
    // (`Ppo::ensure_tensors_fit`): on Vulkan its largest device-local heap, and on a
    // software adapter the host's available memory, no more than the host has.
    if ctx.info.backend == wgpu::Backend::Vulkan {
        let memory = ppo.limits.memory.expect("a Vulkan device reports its memory");
        assert!(memory > ppo.limits.largest_tensor, "device memory {memory} bytes, less than one tensor");
        if ctx.info.device_type == wgpu::DeviceType::Cpu {
            // Not the heap lavapipe reports (2 GiB): what the host has available, to within
            // what this process and others took since burn adopted the device.
            let total = lifters::sim::vecenv::meminfo_bytes("MemTotal").unwrap();
            let available = lifters::sim::vecenv::available_memory().unwrap();
            assert!(
                memory <= total && memory.abs_diff(available) <= total / 4,
                "a software adapter's memory is the host's: {memory} bytes, against {available} available of {total}"
            );
        }
        println!(
            "{TEST}: {:.2} GB of device memory, one tensor at most {:.2} GB",
            memory as f64 * 1e-9,
            binding as f64 * 1e-9
        );
    }
    let five_steps = (5 * n * ol * size_of::<f32>()) as u64;
    // The host's update, the reference, reads its observations from one tensor.
    ppo.limits.largest_tensor = five_steps;
    let mut twin = CpuVecEnv::from_world(&s, env.world().unwrap().clone()).unwrap();
    let mut col = Collector::new(&ppo.policy(), &mut env).unwrap();
    let on_device = gpu_collect::collect(&mut ppo, &mut env, &mut col, false).unwrap();
    assert!(
        on_device.device.is_some() && on_device.obs.is_empty() && on_device.values.is_empty(),
        "a rollout read back that nothing on the host needs"
    );
    let blocks: Vec<usize> = on_device.device.as_ref().unwrap().obs.blocks().iter().map(|b| b.dims()[0] / n).collect();
    assert_eq!(blocks, [5, 5, 2], "steps in each tensor of the rollout's observations");
    let ro = on_device.clone().to_host().unwrap();
    let obs = ro.obs.clone();
    assert_eq!((ro.steps, ro.agents), (12, n));
    assert_eq!(
        (obs.len(), ro.actions.len(), ro.logp.len(), ro.values.len(), ro.last_values.len()),
        (12 * n * ol, 12 * n, 12 * n, 12 * n, n)
    );
    for t in 0..ro.steps {
        let host = twin.observations().unwrap();
        assert!(
            obs[t * n * ol..(t + 1) * n * ol].iter().zip(host).all(|(a, b)| (a - b).abs() <= 1e-5),
            "rollout step {t}: observations differ from the CPU twin's"
        );
        twin.step(Actions::Discrete(&ro.actions[t * n..(t + 1) * n])).unwrap();
        let r = twin.rewards().unwrap();
        assert!(
            ro.extrinsic[t * n..(t + 1) * n].iter().zip(r).all(|(a, b)| (a - b).abs() <= 1e-5),
            "rollout step {t}: rewards differ from the CPU twin's"
        );
        let d = twin.dones().unwrap();
        assert!(
            (0..n).all(|a| ro.dones[t * n + a] == (d[a / s.lifters()] != 0)),
            "rollout step {t}: episode ends differ from the CPU twin's"
        );
    }
    compare(&s, twin.world().unwrap(), env.world().unwrap(), Field::ALL, "after the rollout")
        .unwrap_or_else(|e| panic!("{e}"));
    let ended = ro.dones.iter().filter(|&&d| d).count();
    assert!(ended > 0, "no episode ended inside the rollout");
    assert_eq!(col.stats.returns.len(), ended);
    assert_eq!(col.stats.agent_steps, (12 * n) as u64);
    let p = ppo.policy();
    let x = tensor2(&obs, 12 * n, ol, &device);
    let probs = probabilities(p.model.policy_out(x.clone(), None).0).unwrap();
    let values = to_vec(p.model.values(x, None).0).unwrap();
    for i in 0..12 * n {
        let want = probs[i * ad + ro.actions[i] as usize].max(1e-12).ln();
        assert!((ro.logp[i] - want).abs() < 1e-4, "rollout row {i}: log-probability {} vs {want}", ro.logp[i]);
        assert!((ro.values[i] - values[i]).abs() < 1e-4, "rollout row {i}: value {} vs {}", ro.values[i], values[i]);
    }
    same_update(&mut ppo, &mut host_ppo, &on_device, &ro, "the rollout");
    println!(
        "{TEST}: a {}-step rollout of {n} agents matches the CPU twin, {ended} episode ends ({:.1} s)",
        ro.steps,
        started.elapsed().as_secs_f64()
    );

    // With unsafe moves masked: the masks are the simulator's (the CPU twin's, stepped on
    // the rollout's actions), no masked move is sampled, each log-probability is that of
    // the masked distribution, and the update on the device (its masks made there from the
    // bits) is the host's.
    let cmask = c.clone().with_mask_unsafe_moves(true);
    let masking =
        || Ppo::new(ppo.hyper.clone(), vec![Signal { name: "extrinsic", gamma: 0.99 }], cmask.clone(), &device, 6);
    let (mut ppo, mut host_ppo) = (masking().unwrap(), masking().unwrap());
    let mut twin = CpuVecEnv::from_world(&s, env.world().unwrap().clone()).unwrap();
    let mut col = Collector::new(&ppo.policy(), &mut env).unwrap();
    // Read back for the host as well (as for GAIL), the columns kept on the device.
    let on_device = gpu_collect::collect(&mut ppo, &mut env, &mut col, true).unwrap();
    assert!(on_device.device.is_some(), "a rollout read back for the host lost its device columns");
    let ro = on_device.clone().to_host().unwrap();
    assert_eq!((&on_device.obs, &on_device.unsafe_moves), (&ro.obs, &ro.unsafe_moves));
    assert_eq!(ro.unsafe_moves.len(), 12 * n);
    let p = ppo.policy();
    let mut masked = 0;
    for t in 0..ro.steps {
        let bits = &ro.unsafe_moves[t * n..(t + 1) * n];
        assert_eq!(
            bits,
            &twin.world().unwrap().unsafe_moves[..],
            "masked rollout step {t}: masks differ from the CPU twin's"
        );
        let x = tensor2(&ro.obs[t * n * ol..(t + 1) * n * ol], n, ol, &device);
        let out = p.model.policy_out(x, None).0 + tensor2(&mask_rows(bits, ad), n, ad, &device);
        let probs = probabilities(out).unwrap();
        for a in 0..n {
            let (i, act) = (t * n + a, ro.actions[t * n + a]);
            assert_eq!(bits[a] >> act & 1, 0, "masked rollout step {t}, agent {a}: sampled masked move {act}");
            let want = probs[a * ad + act as usize].max(1e-12).ln();
            assert!(
                (ro.logp[i] - want).abs() < 1e-4,
                "masked rollout row {i}: log-probability {} vs {want}",
                ro.logp[i]
            );
        }
        masked += bits.iter().map(|b| b.count_ones()).sum::<u32>();
        twin.step(Actions::Discrete(&ro.actions[t * n..(t + 1) * n])).unwrap();
    }
    assert!(masked > 0, "nothing was masked in the masked rollout: the check above would not tell");
    same_update(&mut ppo, &mut host_ppo, &on_device, &ro, "the masked rollout");
    println!(
        "{TEST}: a masked rollout ({masked} moves masked) samples no masked move ({:.1} s)",
        started.elapsed().as_secs_f64()
    );

    // With LSTM memory: the memory stays a tensor and is zeroed on the device where an
    // episode ended. Replaying the rollout's observations through the policy on the
    // host path (`Policy::reset_memory` on the rollout's episode ends) gives its
    // log-probabilities, values and stored sequence-start memories.
    let cm = c.clone().with_memory_size(16);
    let hyper = ppo.hyper.clone();
    let lstm = || {
        let mut ppo =
            Ppo::new(hyper.clone(), vec![Signal { name: "extrinsic", gamma: 0.99 }], cm.clone(), &device, 5).unwrap();
        ppo.sequence_length = 4;
        ppo
    };
    let (mut ppo, mut host_ppo) = (lstm(), lstm());
    // Two steps' observations in one tensor: blocks of two steps, so that a block ends
    // inside a sequence of 4, and minibatches of 24 sequences taken in two passes.
    ppo.limits.largest_tensor = 2 * five_steps / 5;
    assert_eq!(ppo.units_per_pass(4, 12 * n, n), 12, "sequences in one pass of the update");
    // Episodes of 7 decisions: with 2, as above, every sequence of 4 would start right
    // after an episode end, from zero memory.
    let mut env = six_factories(&ctx, &paper4(35));
    let mut col = Collector::new(&ppo.policy(), &mut env).unwrap();
    let on_device = gpu_collect::collect(&mut ppo, &mut env, &mut col, false).unwrap();
    let ro = on_device.clone().to_host().unwrap();
    assert_eq!(on_device.device.as_ref().unwrap().obs.blocks().len(), 6, "blocks of two steps");
    assert_eq!(ro.seq_memory.len(), 3);
    assert!(ro.seq_memory[1..].iter().flatten().any(|&x| x != 0.0), "every sequence starts from zero memory");
    assert!(ro.dones.iter().any(|&d| d), "no episode ended inside the LSTM rollout");
    let p = ppo.policy();
    let mut mem = p.model.zero_memory(n, &device);
    for t in 0..ro.steps {
        let m = mem.as_ref().unwrap();
        if t % 4 == 0 {
            let flat: Vec<f32> = m.iter().flat_map(|x| to_vec(x.clone()).unwrap()).collect();
            assert!(
                flat.iter().zip(&ro.seq_memory[t / 4]).all(|(a, b)| (a - b).abs() < 1e-5),
                "LSTM rollout step {t}: the stored memory differs from the replay's"
            );
        }
        let (out, v, next) = p.model.step(tensor2(&ro.obs[t * n * ol..(t + 1) * n * ol], n, ol, &device), Some(m));
        let (probs, v) = (probabilities(out).unwrap(), to_vec(v).unwrap());
        for a in 0..n {
            let i = t * n + a;
            let want = probs[a * ad + ro.actions[i] as usize].max(1e-12).ln();
            assert!(
                (ro.logp[i] - want).abs() < 1e-4 && (ro.values[i] - v[a]).abs() < 1e-4,
                "LSTM rollout step {t}, agent {a}: log-probability {} vs {want}, value {} vs {}",
                ro.logp[i],
                ro.values[i],
                v[a]
            );
        }
        mem = next.map(|m| p.reset_memory(m, &ro.dones[t * n..(t + 1) * n]));
    }
    same_update(&mut ppo, &mut host_ppo, &on_device, &ro, "the LSTM rollout");
    println!("{TEST}: the LSTM rollout replays on the host path ({:.1} s)", started.elapsed().as_secs_f64());

    // Continuous actions: mean + σ·N(0, 1) drawn on the device, written as f32 words
    // and run by the simulator as the CPU twin runs them; their log-probabilities are
    // the Gaussian's, and the noise they imply looks like N(0, 1).
    let mut cfg = ScenarioConfig::builtin("paper-4", 3).unwrap().unwrap();
    cfg.actions.kind = ActionKind::Continuous;
    let sc = Scenario::compile(cfg, 3).unwrap();
    let mut envc = six_factories(&ctx, &sc);
    let cc = NetworkConfig::new(sc.obs_len(), sc.action_dim()).with_continuous(true).with_hidden_units(16).with_seed(6);
    let pc = Policy::new(cc.clone(), ActorCritic::new(&cc, &device).unwrap());
    let dim = sc.action_dim();
    let mut twin = CpuVecEnv::from_world(&sc, envc.world().unwrap().clone()).unwrap();
    let log_std = to_vec(pc.model.log_std.as_ref().unwrap().val()).unwrap();
    let mut zs = vec![];
    for t in 0..5 {
        let obs = gpu_collect::observations(&envc, &device).unwrap();
        let out = pc.model.policy_out(obs, None).0;
        let mean = to_vec(out.clone()).unwrap();
        let sampled = gpu_collect::sample(&pc, out);
        gpu_collect::step(&mut envc, &sampled.actions).unwrap();
        let SampledActions::Continuous(a) = sampled.actions else { panic!("continuous actions expected") };
        let (a, logp) = (to_vec(a).unwrap(), to_vec(sampled.logp).unwrap());
        assert_eq!(a.len(), n * dim);
        twin.step(Actions::Continuous(&a)).unwrap();
        compare(&sc, twin.world().unwrap(), envc.world().unwrap(), Field::ALL, &format!("continuous step {t}"))
            .unwrap_or_else(|e| panic!("{e}"));
        for i in 0..n {
            let mut want = 0.0f64;
            for j in 0..dim {
                let z = (a[i * dim + j] - mean[i * dim + j]) as f64 / (log_std[j] as f64).exp();
                want += -0.5 * z * z - log_std[j] as f64 - 0.5 * std::f64::consts::TAU.ln();
                zs.push(z);
            }
            assert!(
                (logp[i] as f64 - want).abs() < 1e-3,
                "continuous step {t}, agent {i}: log-probability {} vs {want}",
                logp[i]
            );
        }
    }
    let mean_z = zs.iter().sum::<f64>() / zs.len() as f64;
    let var_z = zs.iter().map(|z| (z - mean_z).powi(2)).sum::<f64>() / zs.len() as f64;
    assert!(
        mean_z.abs() < 5.0 / (zs.len() as f64).sqrt() && (0.7..1.4).contains(&var_z),
        "the action noise has mean {mean_z} and variance {var_z}, not N(0, 1)"
    );
    println!(
        "{TEST}: continuous actions: {} noise draws, mean {mean_z:.3}, variance {var_z:.3} ({:.1} s)",
        zs.len(),
        started.elapsed().as_secs_f64()
    );

    // The LSTM's training sequence (`lstm_sequence`, composed from wgpu's own ops) and its
    // backward through time, with a reset inside the sequence, against flex's fused path.
    let lstm_on = |dev: &Device| {
        let ad = dev.clone().autodiff();
        let (steps, b, h) = (5, 3, 4);
        let wave = |n: usize, k: f32| (0..n).map(|j| ((j as f32 + 1.0) * k).sin()).collect::<Vec<_>>();
        let xw = tensor2(&wave(steps * b * 4 * h, 0.37), steps * b, 4 * h, &ad).require_grad();
        let wh = tensor2(&wave(h * 4 * h, 0.53), h, 4 * h, &ad).require_grad();
        let (h0, c0) = (tensor2(&wave(b * h, 0.71), b, h, &ad), tensor2(&wave(b * h, 0.29), b, h, &ad));
        let mut keep = vec![1f32; steps * b];
        keep[2 * b + 1] = 0.0;
        let hs = lstm_sequence(xw.clone(), wh.clone(), h0, c0, tensor2(&keep, steps, b, &ad));
        let grads = (hs.clone() * tensor2(&wave(steps * b * h, 1.3), steps * b, h, &ad)).sum().backward();
        [hs.inner(), xw.grad(&grads).unwrap(), wh.grad(&grads).unwrap()].map(|t| to_vec(t).unwrap())
    };
    let (on_gpu, on_cpu) = (lstm_on(&device), lstm_on(&cpu_device(DEFAULT_CPU)));
    for (what, (gpu, cpu)) in ["h", "d xw", "d wh"].iter().zip(on_gpu.iter().zip(&on_cpu)) {
        for (k, (p, q)) in gpu.iter().zip(cpu).enumerate() {
            assert!((p - q).abs() <= 1e-4 * (1.0 + q.abs()), "{TEST}: lstm_sequence {what}[{k}]: GPU {p}, CPU {q}");
        }
    }

    // A step larger than one tensor can be is refused before anything is allocated, with
    // the fix (every case and its fix: `ppo::tests::tensors_larger_than_…`).
    let mut env = six_factories(&ctx, &s);
    let mut ppo = lstm();
    ppo.limits.largest_tensor = (5 * s.lifters() * cm.widest_row() * size_of::<f32>()) as u64;
    let mut col = Collector::new(&ppo.policy(), &mut env).unwrap();
    let e = format!("{:#}", gpu_collect::collect(&mut ppo, &mut env, &mut col, false).err().unwrap());
    assert!(e.starts_with(&format!("one step of {n} lifters")) && e.ends_with("use at most 5 factories"), "{e}");

    // A minibatch that the memory the rollout leaves cannot hold is taken in passes
    // (`units_per_pass`), and they hold less on the device: configs/ppo.yaml's network on
    // paper-6's rows, one minibatch of a host rollout (its columns uploaded too), taken
    // whole and then in eight passes. The planned bytes are printed beside what burn's
    // allocator reserved; at this size its pages (tens of MB) would hide an estimate too
    // low, so the estimate's measurements are larger ones (docs/gpu.md).
    let p6 = Scenario::compile(ScenarioConfig::builtin("paper-6", 0).unwrap().unwrap(), 0).unwrap();
    let c6 = NetworkConfig::new(p6.obs_len(), p6.action_dim()).with_mask_unsafe_moves(true).with_seed(7);
    let (steps, agents) = (4, 1024);
    let rows = steps * agents;
    let mut held = vec![];
    for passes in [1, 8] {
        let hyper = PpoHyper { batch_size: rows, buffer_size: rows, num_epoch: 1, ..ppo.hyper.clone() };
        let mut ppo = Ppo::new(hyper, vec![Signal { name: "extrinsic", gamma: 0.99 }], c6.clone(), &device, 7).unwrap();
        if passes > 1 {
            // Memory for the rollout and the working set of an eighth of its rows.
            let eighth = (rows / passes) as u64 * ppo.unit_pass_bytes(1);
            ppo.limits.memory = Some(ppo.rollout_bytes(rows as u64, agents) + eighth);
        }
        let per_pass = ppo.units_per_pass(1, rows, agents).min(rows);
        assert_eq!(rows.div_ceil(per_pass), passes, "passes of {per_pass} rows");
        let ro = host_rollout(&c6, steps, agents);
        let before = lifters::learn::nn::device::reserved_memory(&device, true).unwrap().unwrap();
        ppo.update(&ro, 0.0).unwrap();
        let after = lifters::learn::nn::device::reserved_memory(&device, false).unwrap().unwrap();
        let (grew, planned) = (after.saturating_sub(before), ppo.planned_update_bytes(steps, agents));
        println!(
            "{TEST}: an update of {rows} rows in {passes} pass(es) reserved {:.1} MB more, planned {:.1} MB",
            grew as f64 * 1e-6,
            planned as f64 * 1e-6
        );
        held.push(grew);
    }
    // On lavapipe the minibatch has reserved 21–30 MB taken whole and 10.6 MB in eighths,
    // and 31.6 MB with the passes undone: under three quarters says the passes happened.
    if held[0] > 0 {
        assert!(
            4 * held[1] < 3 * held[0],
            "passes of an eighth reserved {} bytes, the whole minibatch {}: not the passes planned",
            held[1],
            held[0]
        );
    } else {
        // A device whose pools kept pages large enough from the sections above.
        println!("{TEST}: the update reserved no new page, so its passes cannot be compared here");
    }

    // `lifters train --backend gpu` end to end: the device loop, the step count, a
    // finite loss, and a policy that loads and acts on the CPU.
    let dir = std::env::temp_dir().join(format!("lifters-test-gpu-rollout-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = dir.join("one-bay.toml");
    // At run time first: benches/gpu-check.sh runs this binary away from where it was built.
    let root = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into());
    std::fs::copy(format!("{root}/configs/one-bay.toml"), &scenario).unwrap();
    std::fs::write(dir.join("c.yaml"), TRAIN_YAML).unwrap();
    let mut o = TrainOptions::new(dir.join("c.yaml"), &scenario.display().to_string(), "g");
    o.runs_dir = dir.clone();
    o.factories = 4;
    o.backend = Backend::Gpu;
    let t0 = Instant::now();
    let r = train(&o).unwrap();
    println!("{TEST}: GPU PPO, {} agent steps in {:.1} s", r.steps, t0.elapsed().as_secs_f64());
    assert_eq!(r.steps, 512);
    // What the device held is reported beside the plan: burn's allocator holds at least
    // the planned rollout and pass after the run (and the model, and its pages).
    let m = r.device_memory.expect("a GPU run reports its device's memory");
    println!("{TEST}: GPU PPO: {m:?}");
    assert!(m.planned.is_some_and(|p| p > 0 && p <= m.reserved) && m.memory.is_some(), "{m:?}");
    let rows = read_metrics(&r.run_dir).unwrap();
    assert!(rows.last().unwrap().policy_loss.is_finite());
    let (policy, _) = lifters::learn::train::load_run_policy(&r.run_dir, &cpu_device(DEFAULT_CPU)).unwrap();
    let report = evaluate(
        &one_bay(200),
        ActorChoice::Trained(&policy, Mode::Sample),
        "gpu-trained",
        1,
        100,
        3000,
        Backend::Cpu,
        || {},
    )
    .unwrap();
    assert_eq!(report.seeds.len(), 1);
    // A rollout whose columns outgrow one tensor stops the run before its directory exists.
    let rows = ctx.largest_binding() / size_of::<f32>() as u64 + 1;
    std::fs::write(dir.join("big.yaml"), TRAIN_YAML.replace("buffer_size: 256", &format!("buffer_size: {rows}")))
        .unwrap();
    let mut big = TrainOptions::new(dir.join("big.yaml"), &scenario.display().to_string(), "too-big");
    (big.runs_dir, big.factories, big.backend) = (dir.clone(), 4, Backend::Gpu);
    let e = format!("{:#}", train(&big).err().unwrap());
    assert!(e.contains("columns (actions, values)") && e.contains("make buffer_size at most"), "{e}");
    assert!(!dir.join("too-big").exists(), "a failed start must not leave a run directory");
    let _ = std::fs::remove_dir_all(&dir);
    println!("{TEST}: done in {:.1} s", started.elapsed().as_secs_f64());
}

/// A host rollout of `steps` steps of `agents` agents for network `c`, its values made up:
/// what an update reads, for measuring it.
fn host_rollout(c: &NetworkConfig, steps: usize, agents: usize) -> Rollout {
    let rows = steps * agents;
    let mut ro = Rollout::empty(steps, agents, c);
    ro.obs = (0..rows * c.obs_len).map(|i| (i * 7919 % 1000) as f32 * 1e-3).collect();
    ro.actions = (0..rows).map(|i| (i % c.action_dim) as u32).collect();
    ro.logp = vec![-(c.action_dim as f32).ln(); rows];
    ro.values = vec![0.1; rows];
    ro.rewards = (0..rows).map(|i| (i % 5) as f32 * 0.1).collect();
    ro.extrinsic = ro.rewards.clone();
    ro.dones = vec![false; rows];
    ro.last_values = vec![0.0; agents];
    ro.last_obs = vec![0.5; agents * c.obs_len];
    if c.mask_unsafe_moves {
        ro.unsafe_moves = (0..rows).map(|i| (i % 3) as u32).collect();
    }
    ro
}

/// `ppo`'s update of `on_device`, a rollout kept on the device, is `host_ppo`'s update of
/// the same rollout read back (`host`), from the same weights and minibatch order. The
/// advantages are summed in f32 on the device and in f64 on the host, so they agree to
/// rounding, not bit for bit: the losses within 1e-4 relative, and each of the policy
/// and value heads closer to each other than 1e-4 of how far the update moved it (both
/// updates run on this device, so only the advantages' rounding differs).
fn same_update(ppo: &mut Ppo, host_ppo: &mut Ppo, on_device: &Rollout, host: &Rollout, what: &str) {
    let weights = |p: &Ppo| {
        let m = p.policy().model;
        [m.policy_head.weight.val(), m.value_heads.weight.val()].map(|w| to_vec(w).unwrap())
    };
    let before = weights(host_ppo);
    let l = ppo.update(on_device, 0.0).unwrap();
    // The same minibatch order: collect drew the device's seed from the trainer's stream.
    host_ppo.rng.next_u64();
    let lh = host_ppo.update(host, 0.0).unwrap();
    let near = |a: f32, b: f32| (a - b).abs() <= 1e-4 * (1.0 + b.abs());
    assert!(
        near(l.policy, lh.policy) && near(l.value, lh.value) && near(l.entropy, lh.entropy),
        "{what}: the update on the device ({l:?}) vs on the host ({lh:?})"
    );
    let (wd, wh) = (weights(ppo), weights(host_ppo));
    for (k, head) in ["policy head", "value heads"].iter().enumerate() {
        let moved_by = wh[k].iter().zip(&before[k]).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
        let apart = wd[k].iter().zip(&wh[k]).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
        println!(
            "{TEST}: {what}: the update moved the {head} by up to {moved_by:.2e}, device and host {apart:.2e} apart"
        );
        assert!(
            moved_by > 1e-4 && apart <= 1e-4 * moved_by,
            "{what}: the update moved the {head} by up to {moved_by}, the device's and the host's are {apart} apart"
        );
    }
}

const TRAIN_YAML: &str = "
behaviors:
  Lifter:
    trainer_type: ppo
    hyperparameters:
      batch_size: 128
      buffer_size: 256
      learning_rate: 1.0e-3
      beta: 1.0e-2
      epsilon: 0.2
      lambd: 0.95
      num_epoch: 1
      learning_rate_schedule: linear
    network_settings:
      hidden_units: 16
      num_layers: 2
    reward_signals:
      extrinsic:
        gamma: 0.99
    max_steps: 512
    time_horizon: 64
    summary_freq: 8192
    checkpoint_interval: 20000
";

/// A GPU error outside every error scope, once burn has adopted the device, waits for
/// `take_error` as an error naming it; cubecl's handler would panic. A context of its own,
/// so that no other test's `checked` can take this error or see it.
#[test]
fn an_uncaptured_gpu_error_after_burn_adopts_the_device_is_an_error() {
    const TEST: &str = "an_uncaptured_gpu_error_after_burn_adopts_the_device_is_an_error";
    let Some(ctx) = or_skip(TEST, GpuContext::new().map_err(|e| format!("{e:#}"))) else {
        return;
    };
    lifters::learn::nn::device::adopt(&ctx).unwrap();
    // Mappable for reading and a storage buffer: invalid without MAPPABLE_PRIMARY_BUFFERS,
    // which the context never requests.
    let _invalid = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("invalid on purpose"),
        size: 16,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    let e = ctx.take_error().expect_err("the invalid buffer's error");
    assert!(e.to_string().starts_with("uncaptured GPU error"), "{e}");
    ctx.take_error().expect("one error, taken once");
}

//! One rollout loop (`lifters::env::rollout`) drives every policy — random moves, the
//! demonstrator, a trained network — for `simulate`, `render`, `eval` and
//! `record-demos`: the same seed gives the same run whichever command asks for it, and
//! every policy works on continuous-action scenarios too.

use crate::support::{lifters, scratch};
use std::path::{Path, PathBuf};

const ONE_BAY: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/one-bay.toml");

fn ok(args: &[&str]) -> String {
    let out = lifters(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).expect("UTF-8 output")
}

fn json(args: &[&str]) -> serde_json::Value {
    serde_json::from_str(&ok(args)).expect("one JSON object on stdout")
}

/// A tiny PPO run on the one-bay testbed: a few hundred agent steps, enough for a policy
/// file, not for skill.
fn tiny_run(dir: &Path) -> PathBuf {
    let cfg = dir.join("ppo.yaml");
    std::fs::write(
        &cfg,
        "behaviors:\n  L:\n    trainer_type: ppo\n    hyperparameters:\n      batch_size: 64\n      buffer_size: 128\n      \
         num_epoch: 1\n    network_settings:\n      hidden_units: 16\n    max_steps: 256\n",
    )
    .unwrap();
    let runs = dir.join("runs");
    let args = [
        "train",
        "--config",
        cfg.to_str().unwrap(),
        "--scenario",
        ONE_BAY,
        "--run-id",
        "tiny",
        "--runs-dir",
        runs.to_str().unwrap(),
        "--factories",
        "2",
    ];
    ok(&args);
    runs.join("tiny")
}

/// Frames of a GIF file, counted from its block structure (GIF89a specification §§ 18–27).
fn gif_frames(bytes: &[u8]) -> usize {
    assert!(bytes.starts_with(b"GIF89a") || bytes.starts_with(b"GIF87a"), "not a GIF");
    let flags = bytes[10];
    let mut at = 13 + if flags & 0x80 != 0 { 3 << ((flags & 7) + 1) } else { 0 };
    let skip_sub_blocks = |mut at: usize| {
        while bytes[at] != 0 {
            at += bytes[at] as usize + 1;
        }
        at + 1
    };
    let mut frames = 0;
    loop {
        match bytes[at] {
            0x21 => at = skip_sub_blocks(at + 2),
            0x2c => {
                frames += 1;
                let local = bytes[at + 9];
                at += 10 + if local & 0x80 != 0 { 3 << ((local & 7) + 1) } else { 0 };
                at = skip_sub_blocks(at + 1);
            }
            0x3b => return frames,
            b => panic!("byte {b:#x} at {at} starts no GIF block"),
        }
    }
}

#[test]
fn a_trained_policy_drives_simulate_render_and_eval_alike() {
    let dir = scratch("drivers-trained");
    let run = tiny_run(&dir);
    let run = run.to_str().unwrap();
    // `simulate --run` takes the run's scenario and policy; seed 0 is what `eval` runs first.
    let sim = json(&["simulate", "--run", run, "--factories", "1", "--steps", "400", "--seed", "0", "--json"]);
    assert_eq!(sim["scenario"], ONE_BAY, "{sim}");
    assert!(sim["policy"].as_str().unwrap().starts_with("trained"), "{sim}");
    let eval = json(&["eval", "--run", run, "--seeds", "1", "--steps", "400", "--json"]);
    let seed = &eval["seeds"][0];
    assert_eq!(seed["bricks_delivered"], sim["bricks_delivered"], "eval {eval} vs simulate {sim}");
    for figure in ["contacts", "blocked_steps"] {
        let total: u64 = sim[figure].as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum();
        assert_eq!(seed[figure].as_u64(), Some(total), "{figure}: eval {eval} vs simulate {sim}");
    }
    assert_eq!(seed["mean_reward"], sim["mean_reward_per_lifter"], "eval {eval} vs simulate {sim}");
    // A trained policy on a scenario of another shape is refused in one line.
    let out = lifters(&["simulate", "--run", run, "--scenario", "paper-6", "--steps", "1"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("81 observation floats") && err.contains("157"), "{err}");
    // And it renders: the first picture, then one every 10 of the 40 steps.
    let gif = dir.join("episode.gif");
    ok(&["render", "--run", run, "--steps", "40", "--every", "10", "--width", "300", "--out", gif.to_str().unwrap()]);
    assert_eq!(gif_frames(&std::fs::read(&gif).unwrap()), 5);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_policy_drives_a_continuous_action_scenario() {
    let dir = scratch("drivers-continuous");
    let toml = dir.join("one-bay-continuous.toml");
    let text = std::fs::read_to_string(ONE_BAY).unwrap();
    std::fs::write(&toml, format!("{text}\n[actions]\nkind = \"continuous\"\n")).unwrap();
    let scenario = toml.to_str().unwrap();
    let run = |policy: &str| {
        json(&["simulate", "--scenario", scenario, "--policy", policy, "--factories", "2", "--steps", "600", "--json"])
    };
    let demo = run("demonstrator");
    assert!(demo["bricks_delivered"].as_u64().unwrap() >= 4, "the demonstrator delivers at full speed: {demo}");
    let random = run("random");
    let total = |v: &serde_json::Value| {
        v["blocked_steps"].as_object().unwrap().values().map(|x| x.as_u64().unwrap()).sum::<u64>()
    };
    assert!(
        total(&random) > 0 && total(&demo) == 0,
        "random moves collide, the demonstrator's do not: {random} {demo}"
    );
    assert!(demo["bricks_delivered"].as_u64() > random["bricks_delivered"].as_u64(), "{random} {demo}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn record_demos_and_simulate_see_the_same_demonstrator() {
    let dir = scratch("drivers-record");
    let demo = dir.join("d.demo");
    let printed =
        ok(&["record-demos", "--scenario", ONE_BAY, "--episodes", "2", "--seed", "4", "--out", demo.to_str().unwrap()]);
    let recorded: u64 = printed
        .split(" bricks delivered")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no brick count in {printed}"));
    // Two episodes are recorded side by side, as two factories of the round's seed.
    let sim = json(&[
        "simulate",
        "--scenario",
        ONE_BAY,
        "--policy",
        "demonstrator",
        "--factories",
        "2",
        "--steps",
        "200",
        "--seed",
        "4",
        "--json",
    ]);
    assert!(recorded > 0);
    assert_eq!(sim["bricks_delivered"].as_u64(), Some(recorded), "{printed} vs {sim}");
    let _ = std::fs::remove_dir_all(&dir);
}

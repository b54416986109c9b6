//! The learning subcommands' contracts: demo files, one-line errors with exit 2, eval JSON.

use crate::support::{lifters, scratch};

fn one_line_error(args: &[&str], needle: &str) {
    let out = lifters(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?} should fail: {err}");
    let line = err.lines().last().unwrap_or("");
    assert!(line.starts_with("error: ") && line.contains(needle), "{args:?}: {err}");
    assert_eq!(err.lines().filter(|l| l.starts_with("error")).count(), 1, "{err}");
}

/// A table of damages and the line each must produce (~90 lines, most of it the table).
#[test]
#[allow(clippy::too_many_lines)] // a test table
fn damaged_demo_files_stop_training_with_one_line_saying_how() {
    let dir = scratch("learn-cli");
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/one-bay.toml");
    let demo = dir.join("d.demo");
    let out = lifters(&["record-demos", "--scenario", scenario, "--episodes", "1", "--out", demo.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(&demo).unwrap();
    let variants = [
        ("truncated.demo", bytes[..bytes.len() / 2].to_vec(), "truncated"),
        (
            "corrupted.demo",
            {
                let mut b = bytes.clone();
                b[100] ^= 0x10;
                b
            },
            "corrupted",
        ),
        ("notademo.demo", b"hello world, this is not a demo file".to_vec(), "not a lifters demonstration file"),
    ];
    for (name, data, needle) in variants {
        let path = dir.join(name);
        std::fs::write(&path, data).unwrap();
        let cfg = dir.join(format!("{name}.yaml"));
        std::fs::write(
            &cfg,
            format!(
                "behaviors:\n  L:\n    trainer_type: ppo\n    behavioral_cloning:\n      demo_path: {}\n",
                path.display()
            ),
        )
        .unwrap();
        let runs = dir.join("runs");
        one_line_error(
            &[
                "train",
                "--config",
                cfg.to_str().unwrap(),
                "--scenario",
                scenario,
                "--run-id",
                name,
                "--runs-dir",
                runs.to_str().unwrap(),
            ],
            needle,
        );
        assert!(!runs.join(name).exists(), "a failed start must not leave a run directory");
    }
    // The intact file on a scenario with other observations: a mismatch, naming both sizes.
    let cfg = dir.join("ok.yaml");
    std::fs::write(
        &cfg,
        format!(
            "behaviors:\n  L:\n    trainer_type: ppo\n    reward_signals:\n      gail:\n        demo_path: {}\n",
            demo.display()
        ),
    )
    .unwrap();
    one_line_error(
        &[
            "train",
            "--config",
            cfg.to_str().unwrap(),
            "--scenario",
            "paper-1",
            "--run-id",
            "m",
            "--runs-dir",
            dir.join("runs").to_str().unwrap(),
        ],
        "81 observation floats, the scenario has 157",
    );
    one_line_error(
        &[
            "train",
            "--config",
            concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"),
            "--scenario",
            "paper-1",
            "--run-id",
            "c",
        ],
        "trainer config",
    );
    one_line_error(&["eval", "--policy", "trained"], "needs --run");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn more_factories_than_memory_holds_stop_training_before_the_run_directory() {
    let dir = scratch("too-many");
    let runs = dir.join("runs");
    let args = ["train", "--config", "configs/ppo.yaml", "--scenario", "paper-1", "--factories", "1000000000"];
    let tail = ["--run-id", "huge", "--runs-dir", runs.to_str().unwrap()];
    one_line_error(&[&args[..], &tail[..]].concat(), "of memory available, which holds the state of at most");
    assert!(!runs.join("huge").exists(), "a failed start must not leave a run directory");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_noise_or_decision_period_is_one_line_naming_it() {
    for noise in ["1.5", "-0.1"] {
        one_line_error(&["record-demos", "--scenario", "paper-1", "--noise", noise, "--out", "x.demo"], "--noise");
    }
    let dir = scratch("period");
    for (period, needle) in [("0", "decision_period"), ("-5", "decision_period"), ("7", "multiple of decision_period")]
    {
        let path = dir.join(format!("period{period}.toml"));
        std::fs::write(&path, format!("decision_period = {period}\n")).unwrap();
        one_line_error(&["record-demos", "--scenario", path.to_str().unwrap(), "--out", "x.demo"], needle);
    }
    assert!(!std::path::Path::new("x.demo").exists(), "a refused recording writes nothing");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_json_reports_every_seed_and_the_mean() {
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/one-bay.toml");
    let out = lifters(&[
        "eval",
        "--policy",
        "demonstrator",
        "--scenario",
        scenario,
        "--seeds",
        "2",
        "--steps",
        "600",
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["seeds"].as_array().unwrap().len(), 2);
    for key in ["bricks_delivered", "contacts", "blocked_steps", "mean_reward"] {
        assert!(v[key]["mean"].is_number() && v[key]["spread"].is_number(), "{key}: {v}");
    }
    assert!(v["bricks_delivered"]["mean"].as_f64().unwrap() > 5.0, "the demonstrator delivers: {v}");
}

/// `eval --run R --policy demonstrator` measures the demonstrator on the run's scenario
/// (the baseline beside a trained policy), without --scenario.
#[test]
fn eval_of_the_demonstrator_takes_the_runs_scenario() {
    let dir = scratch("eval-run");
    let info = lifters::learn::train::RunInfo {
        scenario: concat!(env!("CARGO_MANIFEST_DIR"), "/configs/one-bay.toml").into(),
        seed: 0,
        factories: 1,
        backend: "cpu".into(),
        trainer_type: "ppo".into(),
        obs_len: 81,
    };
    std::fs::write(dir.join("run.json"), serde_json::to_string(&info).unwrap()).unwrap();
    let out = lifters(&[
        "eval",
        "--run",
        dir.to_str().unwrap(),
        "--policy",
        "demonstrator",
        "--seeds",
        "1",
        "--steps",
        "600",
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["scenario"], "one-bay", "{v}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn masking_a_continuous_scenario_is_one_line_naming_the_key() {
    let dir = scratch("mask-continuous");
    let scenario = dir.join("continuous.toml");
    let one_bay = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/one-bay.toml")).unwrap();
    std::fs::write(&scenario, format!("{one_bay}\n[actions]\nkind = \"continuous\"\n")).unwrap();
    let config = dir.join("mask.yaml");
    std::fs::write(
        &config,
        "behaviors:\n  L:\n    trainer_type: ppo\n    network_settings:\n      mask_unsafe_moves: true\n",
    )
    .unwrap();
    let runs = dir.join("runs");
    one_line_error(
        &[
            "train",
            "--config",
            config.to_str().unwrap(),
            "--scenario",
            scenario.to_str().unwrap(),
            "--runs-dir",
            runs.to_str().unwrap(),
            "--run-id",
            "masked",
        ],
        "mask_unsafe_moves: scenario",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

//! The command line's contracts: JSON fields, determinism, one-line errors with exit 2,
//! pictures written.

use crate::support::{lifters, scratch};

fn json(args: &[&str]) -> serde_json::Value {
    let out = lifters(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

#[test]
fn simulate_json_has_the_documented_fields_and_is_deterministic() {
    let args = [
        "simulate",
        "--scenario",
        "paper-4",
        "--policy",
        "demonstrator",
        "--factories",
        "3",
        "--steps",
        "400",
        "--seed",
        "7",
        "--json",
    ];
    let mut a = json(&args);
    let mut b = json(&args);
    for field in [
        "scenario",
        "factories",
        "lifters",
        "steps",
        "seed",
        "bricks_delivered",
        "picks",
        "collections_completed",
        "bricks_on_floor",
        "bricks_carried",
        "bricks_spawned",
        "contacts",
        "blocked_steps",
        "mean_reward_per_lifter",
        "agent_steps_per_s",
    ] {
        assert!(a.get(field).is_some(), "missing field `{field}` in {a}");
    }
    for kind in ["wall", "lifter", "human", "truck", "obstacle", "machine"] {
        for figure in ["contacts", "blocked_steps"] {
            assert!(a[figure].get(kind).is_some(), "missing {figure}.{kind}");
        }
    }
    assert_eq!(a["lifters"], 4);
    assert_eq!(a["factories"], 3);
    assert!(a["bricks_delivered"].as_u64().unwrap() > 0, "the demonstrator delivers within 400 steps: {a}");
    let conserved = a["bricks_on_floor"].as_u64().unwrap()
        + a["bricks_carried"].as_u64().unwrap()
        + a["bricks_delivered"].as_u64().unwrap()
        + a["bricks_retired"].as_u64().unwrap();
    assert_eq!(conserved, a["bricks_spawned"].as_u64().unwrap(), "{a}");
    for speed in ["agent_steps_per_s", "decisions_per_s"] {
        a.as_object_mut().unwrap().remove(speed);
        b.as_object_mut().unwrap().remove(speed);
    }
    assert_eq!(a, b, "identical arguments must give identical results");

    let c = json(&[
        "simulate",
        "--scenario",
        "paper-4",
        "--policy",
        "random",
        "--factories",
        "3",
        "--steps",
        "400",
        "--seed",
        "8",
        "--json",
    ]);
    assert_ne!(a["blocked_steps"], c["blocked_steps"], "a different seed and policy should change the run");
}

/// `lifters scenario` prints a file that describes the scenario exactly: simulating the
/// file gives what simulating the built-in gives.
#[test]
fn a_printed_scenario_is_the_same_factory() {
    let out = lifters(&["scenario", "shared-6"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let dir = scratch("cli-scenario");
    let file = dir.join("floor.toml");
    std::fs::write(&file, &out.stdout).unwrap();
    let run = |scenario: &str| {
        let mut v = json(&[
            "simulate",
            "--scenario",
            scenario,
            "--policy",
            "demonstrator",
            "--steps",
            "300",
            "--seed",
            "3",
            "--json",
        ]);
        for volatile in ["agent_steps_per_s", "decisions_per_s", "scenario"] {
            v.as_object_mut().unwrap().remove(volatile);
        }
        v
    };
    let built_in = run("shared-6");
    assert_eq!(run(file.to_str().unwrap()), built_in);
    assert!(built_in["bricks_delivered"].as_u64().unwrap() > 0, "{built_in}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_is_one_line_and_exit_code_2() {
    for (args, needle) in [
        (vec!["simulate", "--scenario", "nowhere.toml"], "unknown scenario `nowhere.toml`"),
        (vec!["simulate", "--scenario", "factory-99"], "1..=64"),
        (vec!["simulate", "--scenario", "shared-0"], "`shared-0`: the lifter count must be 1..=64"),
        (vec!["simulate", "--scenario", "shared-65"], "`shared-65`: the lifter count must be 1..=64"),
        (vec!["scenario", "shared-65"], "`shared-65`: the lifter count must be 1..=64"),
        (vec!["simulate", "--factories", "0"], "factories must be at least 1"),
        // 8 TB of state: refused before allocating, where the OOM killer would end it silently.
        (vec!["simulate", "--factories", "1000000000"], "of memory available, which holds the state of at most"),
        (vec!["render", "--out", "picture.bmp"], ".png or .gif"),
        (vec!["simulate", "--steps", "many"], "invalid value"),
        (vec!["bench", "--resident"], "--resident needs --backend gpu"),
        (vec!["bench", "--backend", "gpu", "--constant-counts"], "--constant-counts needs --resident"),
        (vec!["bench", "--backend", "gpu", "--ray-threads"], "--ray-threads needs --resident"),
        (vec!["bench", "--backend", "gpu", "--unfused"], "--unfused needs --resident"),
        (vec!["bench", "--lifters", "6,0"], "--lifters must be 1..=64"),
    ] {
        let out = lifters(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        if args[0] != "simulate" || !args.contains(&"many") {
            assert_eq!(err.trim_end().lines().count(), 1, "{args:?} should fail in one line: {err}");
        }
    }
}

#[test]
fn a_misspelt_wgpu_backend_is_named() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lifters"))
        .args(["bench", "--backend", "gpu", "--factories", "1"])
        .env("WGPU_BACKEND", "vulkn")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        err.trim_end(),
        "error: WGPU_BACKEND=vulkn: `vulkn` is not a wgpu backend (vulkan, metal, dx12, gl, webgpu)"
    );
}

#[test]
fn a_bad_scenario_file_names_the_field() {
    let dir = scratch("cli");
    let path = dir.join("bad.toml");
    std::fs::write(&path, "spawns = [[1250, 1400]]\n[observations]\nrays = 999\n").unwrap();
    let out = lifters(&["simulate", "--scenario", path.to_str().unwrap(), "--steps", "1"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("observations.rays"), "{err}");
}

#[test]
fn render_writes_a_png_and_a_gif() {
    let dir = scratch("render");
    for (name, steps) in [("f.png", "50"), ("f.gif", "30")] {
        let path = dir.join(name);
        let out = lifters(&[
            "render",
            "--scenario",
            "paper-4",
            "--steps",
            steps,
            "--every",
            "10",
            "--width",
            "400",
            "--out",
            path.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let bytes = std::fs::read(&path).unwrap();
        let magic: &[u8] = if name.ends_with("png") { b"\x89PNG" } else { b"GIF8" };
        assert!(bytes.starts_with(magic) && bytes.len() > 2000, "{name}: {} bytes", bytes.len());
    }
}

#[test]
fn bench_json_reports_every_configuration() {
    let v = json(&["bench", "--lifters", "1,6", "--factories", "1,4", "--seconds", "0.05", "--json"]);
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    for r in rows {
        assert!(r["agent_steps_per_s"].as_f64().unwrap() > 0.0, "{r}");
    }
}

/// `bench --resident` on the GPU (lavapipe in CI): a rate and, where the adapter has
/// timestamp queries, every pass's share of a decision, each rule in one pass in step
/// order (fused passes named `a+b`), or with `--unfused` each rule alone; with
/// `--stage-obs-stores`, the lifters a workgroup of the staged pass. Skipped without an
/// adapter unless `LIFTERS_REQUIRE_GPU=1`.
#[test]
fn bench_resident_reports_a_rate_and_the_kernel_split() {
    let rules: Vec<&str> = lifters::sim::rules::RULES.iter().map(|r| r.name).collect();
    for (unfused, staged) in [(false, false), (true, false), (false, true)] {
        let mut args = vec![
            "bench",
            "--backend",
            "gpu",
            "--resident",
            "--lifters",
            "6",
            "--factories",
            "8",
            "--seconds",
            "0.05",
            "--per-submit",
            "2",
            "--json",
        ];
        if unfused {
            args.push("--unfused");
        }
        if staged {
            args.push("--stage-obs-stores");
        }
        let out = lifters(&args);
        if !out.status.success() {
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(
                !std::env::var("LIFTERS_REQUIRE_GPU").is_ok_and(|v| v == "1"),
                "LIFTERS_REQUIRE_GPU=1 but `lifters bench --resident` failed: {err}"
            );
            eprintln!("bench --resident skipped: {err}");
            return;
        }
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!((v["resident"].as_bool(), v["unfused"].as_bool()), (Some(true), Some(unfused)), "{v}");
        let row = &v["rows"][0];
        assert!(row["agent_steps_per_s"].as_f64().unwrap() > 0.0, "{row}");
        assert_eq!(row["decisions"].as_u64().unwrap() % 2, 0, "whole submissions of 2 decisions: {row}");
        let rows = row["staged_obs_rows"].as_u64();
        assert_eq!(rows.is_some(), staged, "{row}");
        assert!(rows.is_none_or(|r| (1..=64).contains(&r)), "{row}");
        if let Some(split) = row["kernel_seconds"].as_array() {
            let passes: Vec<&str> = split.iter().map(|k| k[0].as_str().unwrap()).collect();
            let named: Vec<&str> = passes.iter().flat_map(|p| p.split('+')).collect();
            assert_eq!(named, rules, "every rule once, in step order: {row}");
            assert_eq!(passes.len() < rules.len(), !unfused, "fused by default, not with --unfused: {row}");
            assert!(split.iter().all(|k| k[1].as_f64().unwrap() >= 0.0), "{row}");
        }
    }
}

//! The run directory's files besides the checkpoints: `config.yaml`, `run.json`, writing
//! `metrics.csv` (its rows: [`crate::learn::train::metrics`]), and the policy a run left behind.

use super::checkpoint::{CKPT_MAGIC, CKPT_VERSION, TrainState, checkpoints, section};
use super::metrics::{METRICS_HEADER, MetricsRow, read_metrics};
use crate::learn::data::binfile::{read_sections, write_atomic};
use crate::learn::infer::policy::{Policy, load_module};
use crate::learn::nn::model::ActorCritic;
use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What `run.json` records about a run.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RunInfo {
    pub scenario: String,
    pub seed: u32,
    pub factories: usize,
    pub backend: String,
    pub trainer_type: String,
    pub obs_len: usize,
}

/// Replaces `metrics.csv` with the header and `rows`.
fn write_metrics(run_dir: &Path, rows: &[MetricsRow]) -> anyhow::Result<()> {
    let mut text = format!("{METRICS_HEADER}\n");
    for r in rows {
        text.push_str(&r.csv());
        text.push('\n');
    }
    write_atomic(&run_dir.join("metrics.csv"), text.as_bytes())
}

/// Drops the rows written after `step`: a resumed run redoes them.
pub(super) fn truncate_metrics(run_dir: &Path, step: u64) -> anyhow::Result<()> {
    let kept: Vec<MetricsRow> = read_metrics(run_dir)?.into_iter().filter(|r| r.step <= step).collect();
    write_metrics(run_dir, &kept)
}

/// `metrics.csv`, opened for the rows of this process.
pub(super) fn open_metrics(run_dir: &Path) -> anyhow::Result<std::fs::File> {
    std::fs::OpenOptions::new()
        .append(true)
        .open(run_dir.join("metrics.csv"))
        .with_context(|| format!("cannot append to {}", run_dir.join("metrics.csv").display()))
}

pub(super) fn append_metrics(metrics: &mut std::fs::File, row: &MetricsRow, run_dir: &Path) -> anyhow::Result<()> {
    use std::io::Write;
    writeln!(metrics, "{}", row.csv()).with_context(|| format!("writing {}", run_dir.join("metrics.csv").display()))
}

/// A new run's directory with its config, `run.json` and an empty `metrics.csv`; an
/// existing directory is refused rather than mixed into.
pub(super) fn create_run_dir(run_dir: &Path, resolved: &str, info: &RunInfo) -> anyhow::Result<()> {
    anyhow::ensure!(
        !run_dir.exists(),
        "run directory {} already exists; resume it or choose another run id",
        run_dir.display()
    );
    std::fs::create_dir_all(run_dir.join("checkpoints"))
        .with_context(|| format!("cannot create {}", run_dir.display()))?;
    write_atomic(&run_dir.join("config.yaml"), resolved.as_bytes())?;
    write_atomic(&run_dir.join("run.json"), serde_json::to_string_pretty(info)?.as_bytes())?;
    write_metrics(run_dir, &[])
}

/// A resumed run continues only the run this config and these options would start.
pub(super) fn check_resumable(run_dir: &Path, config: &Path, resolved: &str, info: &RunInfo) -> anyhow::Result<()> {
    let saved = std::fs::read_to_string(run_dir.join("config.yaml"))
        .with_context(|| format!("no run to resume at {}", run_dir.display()))?;
    anyhow::ensure!(
        saved == resolved,
        "{} resolves differently from {}, the config of the run to resume; resume with the same config",
        config.display(),
        run_dir.join("config.yaml").display()
    );
    let saved: RunInfo = serde_json::from_str(
        &std::fs::read_to_string(run_dir.join("run.json"))
            .with_context(|| format!("the run to resume at {} has no run.json", run_dir.display()))?,
    )?;
    anyhow::ensure!(
        saved.scenario == info.scenario && saved.seed == info.seed,
        "the run to resume was started with scenario {} and seed {}",
        saved.scenario,
        saved.seed
    );
    Ok(())
}

/// A run's `run.json`: its scenario, seed, factories, backend and trainer type.
pub fn read_run_info(run_dir: &Path) -> anyhow::Result<RunInfo> {
    let path = run_dir.join("run.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("no run at {} (run.json missing)", run_dir.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not a run.json of this version", path.display()))
}

/// The policy a run produced: `policy.bin`, or the newest checkpoint's policy while the
/// run has not finished.
pub fn load_run_policy(run_dir: &Path, device: &burn::prelude::Device) -> anyhow::Result<(Policy, RunInfo)> {
    let info = read_run_info(run_dir)?;
    let final_policy = run_dir.join("policy.bin");
    if final_policy.exists() {
        return Ok((Policy::load(&final_policy, device)?.0, info));
    }
    let Some(path) = checkpoints(run_dir)?.pop() else {
        anyhow::bail!("run {} has neither a policy.bin nor a checkpoint yet", run_dir.display());
    };
    let what = format!("checkpoint {}", path.display());
    let bytes = std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let sections = read_sections(&bytes, CKPT_MAGIC, CKPT_VERSION, &what)?;
    let state: TrainState = serde_json::from_slice(section(&sections, "state", &what)?)
        .with_context(|| format!("{what}: bad state section"))?;
    let model = load_module(ActorCritic::new(&state.network, device)?, section(&sections, "policy", &what)?, &what)?;
    Ok((Policy::new(state.network, model), info))
}

//! `metrics.csv`: one row of training statistics every `summary_freq` steps, the source
//! of truth for a run's curves (`train` writes it, `plot` and the curves read it).

use anyhow::Context;
use std::path::Path;

/// One row of `metrics.csv`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MetricsRow {
    pub step: u64,
    pub wall_seconds: f64,
    /// Mean return of the episodes completed since the last row (NaN when none were).
    pub mean_reward: f64,
    pub episode_length: f64,
    /// Bricks delivered per lifter per 3000 steps (five minutes), over the window.
    pub bricks_per_lifter_5min: f64,
    /// Mean extrinsic reward per agent step over the window.
    pub reward_per_step: f64,
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub gail_loss: f64,
    pub gail_grad_mag_loss: f64,
    pub bc_loss: f64,
    pub learning_rate: f64,
}

/// A column of `metrics.csv`, read from a row.
pub type Column = fn(&MetricsRow) -> f64;

pub const METRICS_HEADER: &str = "step,wall_seconds,mean_reward,episode_length,bricks_per_lifter_5min,reward_per_step,policy_loss,value_loss,entropy,gail_loss,gail_grad_mag_loss,bc_loss,learning_rate";

fn field(v: f64) -> String {
    if v.is_nan() { String::new() } else { format!("{v}") }
}

impl MetricsRow {
    pub fn csv(&self) -> String {
        let v = [
            self.wall_seconds,
            self.mean_reward,
            self.episode_length,
            self.bricks_per_lifter_5min,
            self.reward_per_step,
            self.policy_loss,
            self.value_loss,
            self.entropy,
            self.gail_loss,
            self.gail_grad_mag_loss,
            self.bc_loss,
            self.learning_rate,
        ];
        let mut s = self.step.to_string();
        for x in v {
            s.push(',');
            s.push_str(&field(x));
        }
        s
    }

    pub fn parse(line: &str) -> anyhow::Result<MetricsRow> {
        let f: Vec<&str> = line.split(',').collect();
        anyhow::ensure!(f.len() == 13, "metrics row has {} fields, expected 13: {line}", f.len());
        let num = |s: &str| -> anyhow::Result<f64> {
            if s.is_empty() {
                Ok(f64::NAN)
            } else {
                s.parse::<f64>().with_context(|| format!("bad number `{s}` in metrics row"))
            }
        };
        Ok(MetricsRow {
            step: f[0].parse().with_context(|| format!("bad step `{}` in metrics row", f[0]))?,
            wall_seconds: num(f[1])?,
            mean_reward: num(f[2])?,
            episode_length: num(f[3])?,
            bricks_per_lifter_5min: num(f[4])?,
            reward_per_step: num(f[5])?,
            policy_loss: num(f[6])?,
            value_loss: num(f[7])?,
            entropy: num(f[8])?,
            gail_loss: num(f[9])?,
            gail_grad_mag_loss: num(f[10])?,
            bc_loss: num(f[11])?,
            learning_rate: num(f[12])?,
        })
    }
}

/// Reads a run's metrics.
pub fn read_metrics(run_dir: &Path) -> anyhow::Result<Vec<MetricsRow>> {
    let path = run_dir.join("metrics.csv");
    let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    anyhow::ensure!(lines.next() == Some(METRICS_HEADER), "{} does not start with the metrics header", path.display());
    lines.filter(|l| !l.is_empty()).map(MetricsRow::parse).collect()
}

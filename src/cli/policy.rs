//! Who drives the lifters in `simulate`, `render` and `eval`: a scripted policy, or the
//! trained policy of a run, on the run's scenario unless told otherwise.

use super::PolicyKind;
use lifters::env::{Backend, ScriptedPolicy};
use lifters::learn::infer::eval::ActorChoice;
use lifters::learn::infer::policy::{Mode, Policy};
use lifters::learn::nn::device::device;
use lifters::learn::train::{load_run_policy, read_run_info};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug, Clone)]
pub struct PolicyArgs {
    /// A built-in scenario (shared-N, paper-1, paper-4, paper-6, factory-N, random-N) or a TOML file
    /// [default: the run's scenario with --run, paper-6 otherwise].
    #[arg(long)]
    pub scenario: Option<String>,
    /// Who drives the lifters [default: trained with --run, demonstrator otherwise].
    #[arg(long, value_enum)]
    pub policy: Option<PolicyKind>,
    /// A training run (a run id under --runs-dir, or a run directory) whose policy drives
    /// the lifters.
    #[arg(long)]
    pub run: Option<String>,
    #[arg(long, default_value = "runs")]
    pub runs_dir: PathBuf,
    /// With a trained policy: take the most likely action instead of sampling.
    #[arg(long)]
    pub greedy: bool,
}

/// `run` as a run directory when it is one, else a run id under `runs_dir`.
pub fn run_dir(runs_dir: &Path, run: &str) -> PathBuf {
    if Path::new(run).join("run.json").exists() { PathBuf::from(run) } else { runs_dir.join(run) }
}

/// What [`PolicyArgs`] resolve to: the scenario's name, the loaded policy (if trained)
/// and a label for reports.
pub struct Chosen {
    pub scenario: String,
    pub kind: PolicyKind,
    pub policy: Option<Policy>,
    pub mode: Mode,
    pub label: String,
}

impl PolicyArgs {
    /// Loads what the arguments name; `backend` is where a trained network runs.
    pub fn choose(&self, backend: Backend) -> anyhow::Result<Chosen> {
        let kind =
            self.policy.unwrap_or(if self.run.is_some() { PolicyKind::Trained } else { PolicyKind::Demonstrator });
        let run = self.run.as_ref().map(|r| run_dir(&self.runs_dir, r));
        let policy = match (kind, &run) {
            (PolicyKind::Trained, None) => anyhow::bail!("--policy trained needs --run"),
            (PolicyKind::Trained, Some(dir)) => Some(load_run_policy(dir, &device(backend)?)?.0),
            _ => None,
        };
        // With --run, the scripted policies are measured on the run's scenario too.
        let scenario = match (&self.scenario, &run) {
            (Some(s), _) => s.clone(),
            (None, Some(dir)) => read_run_info(dir)?.scenario,
            (None, None) => "paper-6".to_string(),
        };
        let label = match kind {
            PolicyKind::Trained => format!("trained ({})", self.run.as_deref().unwrap_or_default()),
            PolicyKind::Demonstrator => "demonstrator".into(),
            PolicyKind::Random => "random".into(),
        };
        let mode = if self.greedy { Mode::Greedy } else { Mode::Sample };
        Ok(Chosen { scenario, kind, policy, mode, label })
    }
}

impl Chosen {
    /// The actor for `s`, which must fit a trained policy's shapes.
    pub fn actor_choice(&self, s: &lifters::sim::scenario::Scenario) -> anyhow::Result<ActorChoice<'_>> {
        Ok(match (self.kind, &self.policy) {
            (PolicyKind::Trained, Some(p)) => {
                p.check_fits(s)?;
                ActorChoice::Trained(p, self.mode)
            }
            (PolicyKind::Random, _) => ActorChoice::Scripted(ScriptedPolicy::Random),
            _ => ActorChoice::Scripted(ScriptedPolicy::Demonstrator),
        })
    }
}

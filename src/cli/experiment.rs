//! `lifters experiment`: the paper's evaluation (or any matrix) from one spec.

use crate::cli::choice::choice;
use lifters::env::Backend;
use lifters::experiment::{ExperimentOptions, run};
use std::path::PathBuf;

#[derive(clap::Args, Debug, Clone)]
pub struct ExperimentArgs {
    /// The experiment spec, YAML or TOML (configs/experiments/*.yaml; docs/experiments.md).
    #[arg(long)]
    pub spec: PathBuf,
    /// Where everything goes [default: experiments/<the spec's name>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue an interrupted experiment: finished work is kept, a cell in progress
    /// resumes from its checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Cells trained at once.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    #[arg(long, value_parser = choice::<Backend>(), default_value = "cpu")]
    pub backend: Backend,
}

pub fn run_experiment(a: ExperimentArgs) -> anyhow::Result<()> {
    let o = ExperimentOptions {
        spec: a.spec,
        out: a.out,
        resume: a.resume,
        jobs: a.jobs,
        backend: a.backend,
        show_progress: true,
    };
    let r = run(&o)?;
    println!(
        "{}: {} pieces of work done, {} kept from before, {:.0} s; report: {}",
        r.dir.display(),
        r.done,
        r.kept,
        r.seconds,
        r.report.display()
    );
    Ok(())
}

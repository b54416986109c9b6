//! Subcommands of the `lifters` binary.

pub mod bench;
pub mod choice;
pub mod experiment;
pub mod learn;
pub mod policy;
pub mod render;
pub mod simulate;

use crate::cli::choice::choice;
use clap::{Parser, Subcommand, ValueEnum};
use lifters::env::Backend;

#[derive(Parser, Debug)]
#[command(name = "lifters", version, about = "Collaborative robot lifters in thousands of digital factories at once")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// Who drives the lifters in `simulate` and `render`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PolicyKind {
    /// Uniformly random moves from the counter RNG.
    Random,
    /// The scripted demonstrator: grid path planning, local avoidance, owned bricks only.
    Demonstrator,
    /// The trained policy of a run (`--run`).
    Trained,
}

/// What every command that steps factories needs: where, driven by whom, on which path.
#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    #[command(flatten)]
    pub who: policy::PolicyArgs,
    /// Seeds every random draw (and the layout of random-N).
    #[arg(long, default_value_t = 0)]
    pub seed: u32,
    #[arg(long, value_parser = choice::<Backend>(), default_value = "cpu")]
    pub backend: Backend,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Step factories under a fixed policy and report what happened.
    Simulate(simulate::SimulateArgs),
    /// Draw a factory top-down (PNG) or an episode (animated GIF).
    Render(render::RenderArgs),
    /// Measure agent-steps per second over a grid of sizes.
    Bench(bench::BenchArgs),
    /// Record the scripted demonstrator's episodes for imitation learning.
    RecordDemos(learn::RecordDemosArgs),
    /// Train the shared lifter policy (PPO, SAC, GAIL, BC) from an ML-Agents-style YAML config.
    Train(learn::TrainArgs),
    /// Evaluate a trained policy (or the demonstrator, or random actions) for 3000 steps per seed.
    Eval(learn::EvalArgs),
    /// Time the networks on burn's CPU backends (flex, ndarray).
    BenchNn(learn::BenchNnArgs),
    /// Draw training curves of one or more runs (metrics.csv) to a PNG.
    Plot(learn::PlotArgs),
    /// Run a whole experiment from a spec: train and evaluate a matrix, measure faults and
    /// scaling, draw the figures and write the report.
    Experiment(experiment::ExperimentArgs),
    /// Print a scenario (a built-in or a file) as the TOML file that describes it exactly.
    Scenario(ScenarioArgs),
}

#[derive(clap::Args, Debug)]
pub struct ScenarioArgs {
    /// A built-in scenario (shared-N, paper-1, paper-4, paper-6, factory-N, random-N) or a
    /// TOML file.
    pub scenario: String,
    /// Seeds the layout of random-N.
    #[arg(long, default_value_t = 0)]
    pub seed: u32,
}

fn print_scenario(a: ScenarioArgs) -> anyhow::Result<()> {
    let s = lifters::sim::scenario::load(&a.scenario, a.seed)?;
    print!("{}", toml::to_string(&s.config)?);
    Ok(())
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Simulate(a) => simulate::run(a),
        Command::Render(a) => render::run(a),
        Command::Bench(a) => bench::run(a),
        Command::RecordDemos(a) => learn::record_demos(a),
        Command::Train(a) => learn::run_train(a),
        Command::Eval(a) => learn::run_eval(a),
        Command::BenchNn(a) => learn::bench_nn(a),
        Command::Plot(a) => learn::plot(a),
        Command::Experiment(a) => experiment::run_experiment(a),
        Command::Scenario(a) => print_scenario(a),
    }
}

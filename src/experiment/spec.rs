//! The experiment spec (`configs/experiments/*.yaml`, or TOML): what `lifters experiment`
//! trains, evaluates and measures. Every key is documented in `docs/experiments.md`;
//! unknown keys are refused with one line naming them, and every name the spec uses
//! (scenarios, trainer configs, policies) is checked before anything runs.

use crate::learn::train::config::{Count, TrainerConfig};
use crate::sim::scenario::{self, ScheduledFaultConfig};
use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// Names the output folder (`experiments/<name>/` by default).
    pub name: String,
    /// Scenarios × trainer configs × training seeds, each trained and evaluated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub matrix: Option<Matrix>,
    /// How every policy is tested: `seeds` factories of `steps` steps each.
    #[serde(default)]
    pub eval: EvalSpec,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faults: Option<FaultsSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scaling: Option<ScalingSpec>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Matrix {
    /// Built-in names or TOML files.
    pub scenarios: Vec<String>,
    /// Trainer configs (ML-Agents YAML); a trainer's name is its file's stem.
    pub trainers: Vec<PathBuf>,
    #[serde(default = "first_seed")]
    pub seeds: Vec<u32>,
    /// Decisions per run (replaces each config's `max_steps`).
    pub max_steps: Count,
    #[serde(default = "default_factories")]
    pub factories: usize,
    /// Replace the configs' `summary_freq` / `checkpoint_interval` (small budgets).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub summary_freq: Option<Count>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint_interval: Option<Count>,
    /// Demonstrator episodes recorded per scenario for the configs that read demos.
    #[serde(default = "default_demo_episodes")]
    pub demo_episodes: usize,
    /// Replaces every trainer config's `network_settings.mask_unsafe_moves`, so that the
    /// trainers compared are all masked or none is. Required where the configs disagree.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask_unsafe_moves: Option<bool>,
}

fn first_seed() -> Vec<u32> {
    vec![0]
}
fn default_factories() -> usize {
    16
}
fn default_demo_episodes() -> usize {
    8
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalSpec {
    pub seeds: u32,
    /// Simulated steps per seed; 3000 is the paper's first five minutes.
    pub steps: u32,
}

impl Default for EvalSpec {
    fn default() -> Self {
        EvalSpec { seeds: 5, steps: 3000 }
    }
}

/// The fault-tolerance measurement: every policy under every variant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultsSpec {
    pub scenario: String,
    /// `demonstrator`, `random`, a trainer of this spec's matrix (its run on `scenario`
    /// with the matrix's first seed), or `run:<run directory>`.
    pub policies: Vec<String>,
    pub variants: Vec<FaultVariant>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultVariant {
    pub name: String,
    /// Scheduled faults, as a scenario's `[[faults.scheduled]]` (lifter, step,
    /// repair_after); they replace the scenario's own.
    #[serde(default)]
    pub faults: Vec<ScheduledFaultConfig>,
}

/// Bricks per lifter and speeds as the lifter count grows (`<family>-N`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScalingSpec {
    /// The built-in family measured at each N: `factory` (separate bays) or `shared`
    /// (one floor).
    #[serde(default = "default_family")]
    pub family: String,
    /// The matrix scenario whose trained policies are carried to every N.
    #[serde(default = "default_trained_on")]
    pub trained_on: String,
    pub lifters: Vec<usize>,
    /// As in `faults.policies`: each is evaluated at every N.
    pub policies: Vec<String>,
    /// Factories stepped together for the simulator's speed.
    #[serde(default = "default_factories")]
    pub factories: usize,
    /// Decisions per factory timed for the simulator's speed, under random moves.
    #[serde(default = "default_timed_decisions")]
    pub timed_decisions: u32,
    /// The trainer config timed at each N, for `train_decisions` agent decisions.
    pub trainer: PathBuf,
    #[serde(default = "default_train_decisions")]
    pub train_decisions: Count,
}

fn default_family() -> String {
    "factory".into()
}
fn default_trained_on() -> String {
    "paper-6".into()
}

impl ScalingSpec {
    /// The scenario measured at `n` lifters.
    pub fn scenario(&self, n: usize) -> String {
        format!("{}-{n}", self.family)
    }
}

fn default_timed_decisions() -> u32 {
    200
}
fn default_train_decisions() -> Count {
    Count(16384)
}

/// Who drives the lifters in a fault or scaling measurement.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PolicyRef {
    Demonstrator,
    Random,
    /// A trainer of the matrix, by name.
    Trainer(String),
    /// A run directory made elsewhere.
    Run(PathBuf),
}

impl PolicyRef {
    pub fn parse(s: &str) -> PolicyRef {
        match s {
            "demonstrator" => PolicyRef::Demonstrator,
            "random" => PolicyRef::Random,
            _ => match s.strip_prefix("run:") {
                Some(dir) => PolicyRef::Run(PathBuf::from(dir)),
                None => PolicyRef::Trainer(s.to_string()),
            },
        }
    }
    /// The name in tables and figures.
    pub fn label(&self) -> String {
        match self {
            PolicyRef::Demonstrator => "demonstrator".into(),
            PolicyRef::Random => "random".into(),
            PolicyRef::Trainer(t) => t.clone(),
            PolicyRef::Run(d) => d.file_name().map_or_else(|| d.display().to_string(), |n| n.to_string_lossy().into()),
        }
    }
}

/// A trainer of the matrix: its name and resolved config.
#[derive(Clone, Debug)]
pub struct Trainer {
    pub name: String,
    pub path: PathBuf,
    pub config: TrainerConfig,
}

impl Spec {
    /// Reads YAML (`.yaml`, `.yml`) or TOML (`.toml`) and checks it.
    pub fn load(path: &Path) -> anyhow::Result<Spec> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("cannot read experiment spec {}: {e}", path.display()))?;
        let origin = path.display().to_string();
        let spec: Spec = match path.extension().and_then(|e| e.to_str()) {
            Some("toml") => toml::from_str(&text)
                .map_err(|e| anyhow::anyhow!("experiment spec {origin}: {}", e.message().replace('\n', " ")))?,
            Some("yaml" | "yml") => serde_yaml_ng::from_str(&text)
                .map_err(|e| anyhow::anyhow!("experiment spec {origin}: {}", e.to_string().replace('\n', " ")))?,
            _ => anyhow::bail!("experiment spec {origin}: the file must end in .yaml, .yml or .toml"),
        };
        spec.check().map_err(|e| anyhow::anyhow!("experiment spec {origin}: {e}"))?;
        Ok(spec)
    }

    /// Every name the spec uses, resolved; errors name the key.
    pub fn check(&self) -> anyhow::Result<()> {
        anyhow::ensure!(
            !self.name.is_empty() && self.name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)),
            "name: `{}` must be letters, digits, `-`, `_` or `.`",
            self.name
        );
        anyhow::ensure!(self.eval.seeds >= 1, "eval.seeds: must be at least 1");
        anyhow::ensure!(self.eval.steps >= 1, "eval.steps: must be at least 1");
        anyhow::ensure!(
            self.matrix.is_some() || self.faults.is_some() || self.scaling.is_some(),
            "nothing to do: give at least one of `matrix`, `faults`, `scaling`"
        );
        let trainers = self.trainers()?;
        if let Some(m) = &self.matrix {
            self.check_matrix(m, &trainers)?;
        }
        if let Some(f) = &self.faults {
            self.check_faults(f, &trainers)?;
        }
        if let Some(sc) = &self.scaling {
            self.check_scaling(sc, &trainers)?;
        }
        Ok(())
    }

    fn check_matrix(&self, m: &Matrix, trainers: &[Trainer]) -> anyhow::Result<()> {
        anyhow::ensure!(!m.scenarios.is_empty(), "matrix.scenarios: must name at least one scenario");
        anyhow::ensure!(!m.trainers.is_empty(), "matrix.trainers: must name at least one trainer config");
        anyhow::ensure!(!m.seeds.is_empty(), "matrix.seeds: must hold at least one seed");
        anyhow::ensure!(m.max_steps.0 >= 1, "matrix.max_steps: must be at least 1");
        anyhow::ensure!(m.factories >= 1, "matrix.factories: must be at least 1");
        anyhow::ensure!(m.demo_episodes >= 1, "matrix.demo_episodes: must be at least 1");
        if m.mask_unsafe_moves.is_none() {
            let (masked, unmasked): (Vec<&Trainer>, Vec<&Trainer>) =
                trainers.iter().partition(|t| t.config.mask_unsafe_moves);
            if let (Some(a), Some(b)) = (masked.first(), unmasked.first()) {
                anyhow::bail!(
                    "matrix.mask_unsafe_moves: `{}` masks unsafe moves and `{}` does not; set it to true or false so that every trainer is treated the same",
                    a.name,
                    b.name
                );
            }
        }
        let mut seen = std::collections::BTreeSet::new();
        for s in &m.scenarios {
            let sc = scenario::load(s, 0).with_context(|| format!("matrix.scenarios: {s}"))?;
            crate::env::decisions_in(&sc, self.eval.steps, "eval.steps")?;
            anyhow::ensure!(seen.insert(cell_name(s)), "matrix.scenarios: `{s}` is listed twice");
        }
        // Cells share nothing, so their names must differ (`a` × `b-c` and `a-b` × `c`
        // would both be `a-b-c-s0`).
        let mut cells = std::collections::BTreeMap::new();
        for s in &m.scenarios {
            for t in trainers {
                for &seed in &m.seeds {
                    let id = super::cell_id(s, &t.name, seed);
                    if let Some((s0, t0)) = cells.insert(id.clone(), (s.clone(), t.name.clone())) {
                        anyhow::bail!(
                            "matrix: {s} × {} and {s0} × {t0} would share the run directory `{id}`; rename a config or a seed",
                            t.name
                        );
                    }
                }
            }
        }
        Ok(())
    }

    fn check_faults(&self, f: &FaultsSpec, trainers: &[Trainer]) -> anyhow::Result<()> {
        let s = scenario::load(&f.scenario, 0).with_context(|| format!("faults.scenario: {}", f.scenario))?;
        crate::env::decisions_in(&s, self.eval.steps, "eval.steps")?;
        self.check_policies(&f.policies, "faults.policies", trainers, &f.scenario)?;
        anyhow::ensure!(!f.variants.is_empty(), "faults.variants: must hold at least one variant");
        for (k, v) in f.variants.iter().enumerate() {
            if let Some(late) = v.faults.iter().find(|x| x.step >= self.eval.steps) {
                anyhow::bail!(
                    "faults.variants[{k}] ({}): a fault at step {} never happens within eval.steps {}",
                    v.name,
                    late.step,
                    self.eval.steps
                );
            }
            let mut cfg = s.config.clone();
            cfg.faults.scheduled = v.faults.clone();
            scenario::Scenario::compile(cfg, 0).with_context(|| format!("faults.variants[{k}] ({})", v.name))?;
        }
        Ok(())
    }

    fn check_scaling(&self, sc: &ScalingSpec, trainers: &[Trainer]) -> anyhow::Result<()> {
        anyhow::ensure!(
            ["shared", "factory", "random"].contains(&sc.family.as_str()),
            "scaling.family: `{}` must be shared, factory or random (the built-ins that take a lifter count)",
            sc.family
        );
        anyhow::ensure!(!sc.lifters.is_empty(), "scaling.lifters: must hold at least one count");
        for &n in &sc.lifters {
            scenario::load(&sc.scenario(n), 0).with_context(|| format!("scaling.lifters: {n}"))?;
        }
        anyhow::ensure!(sc.factories >= 1, "scaling.factories: must be at least 1");
        anyhow::ensure!(sc.timed_decisions >= 1, "scaling.timed_decisions: must be at least 1");
        anyhow::ensure!(sc.train_decisions.0 >= 1, "scaling.train_decisions: must be at least 1");
        TrainerConfig::load(&sc.trainer).context("scaling.trainer")?;
        self.check_policies(&sc.policies, "scaling.policies", trainers, &sc.trained_on)?;
        Ok(())
    }

    fn check_policies(
        &self,
        policies: &[String],
        key: &str,
        trainers: &[Trainer],
        trained_on: &str,
    ) -> anyhow::Result<()> {
        anyhow::ensure!(!policies.is_empty(), "{key}: must name at least one policy");
        for p in policies {
            match PolicyRef::parse(p) {
                PolicyRef::Trainer(t) => {
                    anyhow::ensure!(
                        trainers.iter().any(|x| x.name == t),
                        "{key}: `{t}` is not demonstrator, random, run:<dir> or a trainer of matrix.trainers"
                    );
                    let m = self.matrix.as_ref().expect("trainers come from the matrix");
                    anyhow::ensure!(
                        m.scenarios.iter().any(|s| s == trained_on),
                        "{key}: `{t}` is trained only on matrix.scenarios, which do not hold {trained_on}"
                    );
                }
                PolicyRef::Run(dir) => {
                    crate::learn::train::read_run_info(&dir).with_context(|| format!("{key}: {p}"))?;
                }
                PolicyRef::Demonstrator | PolicyRef::Random => {}
            }
        }
        Ok(())
    }

    /// The matrix's trainers, their configs resolved; names are the files' stems.
    pub fn trainers(&self) -> anyhow::Result<Vec<Trainer>> {
        let Some(m) = &self.matrix else { return Ok(vec![]) };
        let mut out: Vec<Trainer> = vec![];
        for path in &m.trainers {
            let config = TrainerConfig::load(path).context("matrix.trainers")?;
            let name = trainer_name(path);
            anyhow::ensure!(
                !out.iter().any(|t| t.name == name),
                "matrix.trainers: two configs are named `{name}` (a trainer's name is its file's stem)"
            );
            out.push(Trainer { name, path: path.clone(), config });
        }
        Ok(out)
    }
}

/// A trainer config's name in cells, tables and figures: its file's stem.
pub fn trainer_name(config: &Path) -> String {
    config.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default()
}

/// A scenario name fit for file names: a TOML path's stem, a built-in name as it is.
pub fn cell_name(scenario: &str) -> String {
    let p = Path::new(scenario);
    let base = if p.extension().is_some() { p.file_stem().map(|s| s.to_string_lossy().to_string()) } else { None };
    base.unwrap_or_else(|| scenario.to_string())
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || "-_.".contains(c) { c } else { '_' })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(yaml: &str) -> anyhow::Result<Spec> {
        let spec: Spec = serde_yaml_ng::from_str(yaml).map_err(|e| anyhow::anyhow!("{e}"))?;
        spec.check()?;
        Ok(spec)
    }

    const BASE: &str = "name: t\nmatrix:\n  scenarios: [paper-1]\n  trainers: [configs/ppo.yaml]\n  max_steps: 1000\n";

    #[test]
    fn a_minimal_spec_takes_the_defaults() {
        let s = parse(BASE).unwrap();
        assert_eq!(s.eval, EvalSpec { seeds: 5, steps: 3000 });
        let m = s.matrix.unwrap();
        assert_eq!((m.seeds, m.factories, m.demo_episodes), (vec![0], 16, 8));
    }

    #[test]
    fn bad_specs_fail_with_one_line_naming_the_problem() {
        let cases = [
            (format!("{BASE}  extra: 1\n"), "unknown field `extra`"),
            (BASE.replace("paper-1", "paper-7"), "matrix.scenarios: paper-7"),
            (BASE.replace("configs/ppo.yaml", "configs/nope.yaml"), "matrix.trainers"),
            (BASE.replace("[configs/ppo.yaml]", "[configs/ppo.yaml, configs/ppo.yaml]"), "named `ppo`"),
            (format!("{BASE}eval:\n  steps: 3001\n"), "eval.steps 3001 is not a whole number"),
            (format!("{BASE}faults:\n  scenario: paper-6\n  policies: [sac]\n  variants: [{{name: a}}]\n"), "`sac`"),
            (
                format!("{BASE}faults:\n  scenario: paper-6\n  policies: [ppo]\n  variants: [{{name: a}}]\n"),
                "do not hold paper-6",
            ),
            (
                format!(
                    "{BASE}faults:\n  scenario: paper-1\n  policies: [demonstrator]\n  variants:\n    - name: a\n      faults: [{{lifter: 3, step: 5}}]\n"
                ),
                "faults.variants[0] (a)",
            ),
            ("name: t\n".to_string(), "nothing to do"),
            (BASE.replace("name: t", "name: a/b"), "name:"),
            (format!("{BASE}eval:\n  steps: 0\n"), "eval.steps: must be at least 1"),
            (
                BASE.replace("[configs/ppo.yaml]", "[configs/ppo.yaml, configs/proposed.yaml]"),
                "matrix.mask_unsafe_moves: `proposed` masks unsafe moves and `ppo` does not",
            ),
            (
                format!(
                    "{BASE}scaling:\n  family: bays\n  lifters: [6]\n  policies: [demonstrator]\n  trainer: configs/ppo.yaml\n"
                ),
                "scaling.family: `bays` must be shared, factory or random",
            ),
            (
                format!(
                    "{BASE}faults:\n  scenario: paper-6\n  policies: [demonstrator]\n  variants:\n    - name: a\n      faults: [{{lifter: 1, step: 3000}}]\n"
                ),
                "never happens",
            ),
        ];
        for (yaml, want) in cases {
            let e = format!("{:#}", parse(&yaml).unwrap_err());
            assert!(e.contains(want), "{yaml}\n→ {e}\n(wanted `{want}`)");
            assert!(!e.contains('\n'), "not one line: {e}");
        }
    }

    /// Every committed spec parses and names only what exists, and the paper's comparisons
    /// treat every trainer the same about masks.
    #[test]
    fn the_committed_specs_parse() {
        // Cargo runs tests in the package's root, which the specs' paths are relative to.
        let dir = Path::new("configs/experiments");
        let mut names = vec![];
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let spec = Spec::load(&path).unwrap_or_else(|e| panic!("{e:#}"));
            names.push(spec.name.clone());
            if let Some(m) = &spec.matrix {
                let masked = match spec.name.as_str() {
                    "paper" | "bays" | "smoke" => Some(false),
                    "masked" => Some(true),
                    _ => m.mask_unsafe_moves,
                };
                assert_eq!(m.mask_unsafe_moves, masked, "{}", path.display());
            }
        }
        names.sort();
        assert_eq!(names, ["bays", "faults", "masked", "paper", "partitions", "scaling", "smoke"]);
        let paper = Spec::load(&dir.join("paper.yaml")).unwrap().matrix.unwrap();
        assert_eq!(paper.scenarios, ["shared-1", "shared-4", "shared-6"], "the paper's matrix is on the shared floor");
    }

    #[test]
    fn scenario_names_become_file_names() {
        assert_eq!(cell_name("paper-6"), "paper-6");
        assert_eq!(cell_name("configs/one-bay.toml"), "one-bay");
        assert_eq!(PolicyRef::parse("run:runs/x"), PolicyRef::Run("runs/x".into()));
        assert_eq!(PolicyRef::parse("proposed"), PolicyRef::Trainer("proposed".into()));
    }
}

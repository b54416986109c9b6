//! The scenario as a TOML file writes it: every tunable of the factory
//! (docs/architecture.md#the-factory), each with the
//! paper's default, unknown keys refused.

use serde::{Deserialize, Serialize};

/// A scenario that failed validation: which field, and why.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("scenario field `{field}`: {reason}")]
pub struct ScenarioError {
    pub field: String,
    pub reason: String,
}

pub(super) fn bad(field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
    ScenarioError { field: field.into(), reason: reason.into() }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Floor {
    /// cm
    pub width: i32,
    /// cm
    pub height: i32,
}
impl Default for Floor {
    fn default() -> Self {
        Self { width: 20_000, height: 20_000 }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct LifterConfig {
    pub radius: i32,
    /// cm per step (0.1 s): 30 = 3 m/s.
    pub speed: i32,
    /// How far beyond its body a lifter's forks reach a brick, cm.
    pub pick_reach: i32,
    /// Each reset moves every spawn point by up to this much on each axis, cm.
    pub spawn_jitter: i32,
}
impl Default for LifterConfig {
    fn default() -> Self {
        Self { radius: 75, speed: 30, pick_reach: 100, spawn_jitter: 100 }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct HumanConfig {
    pub radius: i32,
    /// cm per step: 12 = 1.2 m/s.
    pub speed: i32,
    /// Chance per step, on reaching a waypoint, of stopping for a while.
    pub pause_probability: f64,
    pub pause_min_steps: u32,
    pub pause_max_steps: u32,
}
impl Default for HumanConfig {
    fn default() -> Self {
        Self { radius: 40, speed: 12, pause_probability: 0.3, pause_min_steps: 10, pause_max_steps: 60 }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Rewards {
    pub wall: f32,
    pub lifter: f32,
    pub human: f32,
    pub truck: f32,
    pub obstacle: f32,
    pub pick: f32,
    pub drop: f32,
    pub collection: f32,
}
impl Default for Rewards {
    fn default() -> Self {
        // The paper's Table 2 (docs/architecture.md#rewards).
        Self {
            wall: -0.1,
            lifter: -0.1,
            human: -0.1,
            truck: -0.1,
            obstacle: -0.1,
            pick: 0.3,
            drop: 0.5,
            collection: 1.0,
        }
    }
}

/// When a collision costs its penalty (`rewards.wall` …). The paper's Table 2 lists
/// collisions as events, as Unity's collision callbacks report them: once when a contact
/// begins. That reading is this project's (docs/learning.md).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum CollisionPenalty {
    /// Once per contact: on the step a lifter is first blocked by a kind of thing, not
    /// again while every following step stays blocked by it.
    #[default]
    PerContact,
    /// On every step a move is blocked (the behaviour before contacts were counted).
    PerStep,
}

/// When bricks come back to the stock.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Restock {
    /// A new collection is laid out once the whole collection has been delivered (the
    /// paper's bonus; this design's reading of when stock reappears).
    #[default]
    Collection,
    /// Every delivered brick reappears at once where it was picked up, so no lifter waits
    /// for the others to finish a collection; the bonus still comes every collection's
    /// worth of deliveries.
    OnDelivery,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ActionKind {
    #[default]
    Discrete,
    Continuous,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ActionConfig {
    pub kind: ActionKind,
    /// Adds a fifth discrete action, "stay".
    pub stay: bool,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ObservationConfig {
    pub neighbour_slots: u32,
    pub rays: u32,
    /// cm
    pub ray_length: i32,
}
impl Default for ObservationConfig {
    fn default() -> Self {
        Self { neighbour_slots: 4, rays: 16, ray_length: 2000 }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    /// Lifter i fails at episode step t.
    pub scheduled: Vec<ScheduledFaultConfig>,
    /// Chance per lifter per step of failing.
    pub rate: f64,
    /// Steps until a randomly failed lifter is repaired (0: never).
    pub repair_steps: u32,
}
impl Default for FaultConfig {
    fn default() -> Self {
        Self { scheduled: vec![], rate: 0.0, repair_steps: 0 }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ScheduledFaultConfig {
    pub lifter: u32,
    pub step: u32,
    #[serde(default)]
    pub repair_after: u32,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum BoxKind {
    #[default]
    Obstacle,
    HeavyMachine,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoxConfig {
    pub min: [i32; 2],
    pub max: [i32; 2],
    #[serde(default)]
    pub kind: BoxKind,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TruckConfig {
    pub min: [i32; 2],
    pub max: [i32; 2],
    /// The side the lifters load from: north, south, east or west.
    pub loading_edge: Edge,
    /// Depth of the drop zone in front of the loading edge, cm.
    #[serde(default = "default_zone_depth")]
    pub zone_depth: i32,
}
fn default_zone_depth() -> i32 {
    300
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Edge {
    North,
    South,
    East,
    West,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MachineConfig {
    /// Box size, cm.
    pub size: [i32; 2],
    /// Lower-left corner at either end of its axis-aligned lane.
    pub from: [i32; 2],
    pub to: [i32; 2],
    /// cm per step
    #[serde(default = "default_machine_speed")]
    pub speed: i32,
}
fn default_machine_speed() -> i32 {
    10
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HumanRouteConfig {
    /// A closed loop of waypoints, cm.
    pub route: Vec<[i32; 2]>,
}

/// The whole scenario as written in a TOML file. Every field has the paper's default.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioConfig {
    pub name: String,
    pub floor: Floor,
    /// Steps of 0.1 s before an episode ends and the factory resets; a multiple of
    /// `decision_period`.
    pub max_steps: u32,
    /// Steps per decision: the policy acts every this many steps and its action is held in
    /// between, the rewards of those steps summed (ML-Agents' `DecisionRequester`, whose
    /// default period is 5; the paper does not state its own). 1: a decision every step.
    pub decision_period: u32,
    /// Steps a human or moving machine waits for a lifter in its way before it gives way
    /// (a human turns back to its previous waypoint, a machine reverses), so that no
    /// lifter is cornered for good.
    pub yield_patience: u32,
    /// When a vector environment starts, each factory begins its first episode at its own
    /// random point (a whole number of decisions in), so that a trainer's batch covers
    /// every phase of an episode rather than the same one in every factory.
    pub stagger_starts: bool,
    /// Bricks per lifter in one collection.
    pub collection_per_lifter: u32,
    /// Only a brick's owner (nearest active lifter) may pick it.
    pub partitions: bool,
    /// `per_contact` (default) or `per_step`.
    pub collision_penalty: CollisionPenalty,
    /// `collection` (default) or `on_delivery`.
    pub restock: Restock,
    pub lifter: LifterConfig,
    pub human: HumanConfig,
    pub rewards: Rewards,
    pub actions: ActionConfig,
    pub observations: ObservationConfig,
    pub faults: FaultConfig,
    /// One spawn point per lifter; their number is the number of lifters.
    pub spawns: Vec<[i32; 2]>,
    /// Brick stock positions; at least `collection_per_lifter` × lifters of them.
    pub stock: Vec<[i32; 2]>,
    pub boxes: Vec<BoxConfig>,
    pub trucks: Vec<TruckConfig>,
    pub machines: Vec<MachineConfig>,
    pub humans: Vec<HumanRouteConfig>,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        Self {
            name: "custom".into(),
            floor: Floor::default(),
            max_steps: 5000,
            decision_period: 5,
            yield_patience: 30,
            stagger_starts: false,
            collection_per_lifter: 12,
            partitions: true,
            collision_penalty: CollisionPenalty::default(),
            restock: Restock::default(),
            lifter: LifterConfig::default(),
            human: HumanConfig::default(),
            rewards: Rewards::default(),
            actions: ActionConfig::default(),
            observations: ObservationConfig::default(),
            faults: FaultConfig::default(),
            spawns: vec![],
            stock: vec![],
            boxes: vec![],
            trucks: vec![],
            machines: vec![],
            humans: vec![],
        }
    }
}

impl ScenarioConfig {
    /// Parses a TOML scenario; errors are one line that names the line and the problem.
    pub fn from_toml(text: &str, origin: &str) -> anyhow::Result<Self> {
        toml::from_str::<ScenarioConfig>(text).map_err(|e| {
            let line = e.span().map(|s| text[..s.start].lines().count().max(1));
            let msg = e.message().replace('\n', " ");
            // The line itself names the field (`decision_period = -5`).
            let shown = |l: usize| text.lines().nth(l - 1).map(str::trim).filter(|t| !t.is_empty() && t.len() <= 80);
            match line {
                Some(l) => match shown(l) {
                    Some(t) => anyhow::anyhow!("scenario file {origin}, line {l} (`{t}`): {msg}"),
                    None => anyhow::anyhow!("scenario file {origin}, line {l}: {msg}"),
                },
                None => anyhow::anyhow!("scenario file {origin}: {msg}"),
            }
        })
    }
}

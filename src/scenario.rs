//! Scenarios: the factory layout and every tunable of DESIGN §2, as a TOML-readable
//! configuration ([`ScenarioConfig`]) and its validated, compiled form ([`Scenario`]),
//! the flat arrays and [`Params`] that both simulation paths read.
//!
//! Built-in names: `paper-1`, `paper-4`, `paper-6` (the paper's agent counts),
//! `factory-N` (1 ≤ N ≤ 64, rows of up to eight work bays) and `random-N` (bays at
//! seeded random places among seeded random obstacles and walkways). See
//! `docs/scenarios.md`.

use crate::broadphase::SolidGrid;
use crate::consts::*;
use crate::geometry::{circle_overlaps_box, segment_circle_overlaps_box};
use crate::layout::*;
use crate::rng::{Sequence, probability_threshold};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A scenario that failed validation: which field, and why.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("scenario field `{field}`: {reason}")]
pub struct ScenarioError {
    pub field: String,
    pub reason: String,
}

fn bad(field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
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
        // DESIGN §2.5, the paper's Table 2.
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
    /// Steps of 0.1 s before an episode ends and the factory resets.
    pub max_steps: u32,
    /// Bricks per lifter in one collection.
    pub collection_per_lifter: u32,
    /// Only a brick's owner (nearest active lifter) may pick it.
    pub partitions: bool,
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
            collection_per_lifter: 12,
            partitions: true,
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

/// A validated scenario, compiled to the arrays both simulation paths read.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub config: ScenarioConfig,
    pub params: Params,
    pub boxes: Vec<StaticBox>,
    pub trucks: Vec<Truck>,
    pub machines: Vec<MachinePath>,
    pub routes: Vec<HumanRoute>,
    pub waypoints: Vec<Vec2i>,
    pub stock: Vec<Vec2i>,
    pub spawns: Vec<Vec2i>,
    pub faults: Vec<ScheduledFault>,
    /// Per ray: unit direction (dx, dy) and its reciprocals (0 for an axis the ray does
    /// not move along), computed once on the host so both paths use the same bits.
    pub ray_dirs: Vec<[f32; 4]>,
    /// Static solids near each point, for lifter moves (CPU path only; see [`SolidGrid`]).
    pub move_grid: SolidGrid,
    /// Static solids within ray range of each point (CPU path only).
    pub ray_grid: SolidGrid,
}

/// Side of one work bay of the built-in layouts, cm (see `docs/scenarios.md`).
pub const BAY: i32 = 2500;
const BAYS_PER_ROW: usize = 8;

impl ScenarioConfig {
    /// A built-in scenario by name, or `None` for an unknown name. `seed` seeds the
    /// layout of `random-N`.
    pub fn builtin(name: &str, seed: u32) -> Result<Option<Self>, ScenarioError> {
        let count = |prefix: &str| -> Option<Result<usize, ScenarioError>> {
            let n = name.strip_prefix(prefix)?;
            Some(match n.parse::<usize>() {
                Ok(n) if (1..=MAX_LIFTERS as usize).contains(&n) => Ok(n),
                _ => Err(bad("scenario", format!("`{name}`: the lifter count must be 1..={MAX_LIFTERS}"))),
            })
        };
        let cfg = match name {
            "paper-1" => paper(1),
            "paper-4" => paper(4),
            "paper-6" => paper(6),
            _ => {
                if let Some(n) = count("factory-") {
                    factory(n?)
                } else if let Some(n) = count("random-") {
                    random(n?, seed)
                } else {
                    return Ok(None);
                }
            }
        };
        Ok(Some(ScenarioConfig { name: name.to_string(), ..cfg }))
    }

    /// Parses a TOML scenario; errors are one line that names the line and the problem.
    pub fn from_toml(text: &str, origin: &str) -> anyhow::Result<Self> {
        toml::from_str::<ScenarioConfig>(text).map_err(|e| {
            let line = e.span().map(|s| text[..s.start].lines().count().max(1));
            let msg = e.message().replace('\n', " ");
            match line {
                Some(l) => anyhow::anyhow!("scenario file {origin}, line {l}: {msg}"),
                None => anyhow::anyhow!("scenario file {origin}: {msg}"),
            }
        })
    }
}

/// One work bay with its lower-left corner at (ox, oy): a truck at the bottom right with
/// its drop zone facing north, a 4 × 3 pallet of brick slots at the top left, a rack
/// between the two (so every trip detours around it) and one on the right, a spawn point
/// in the middle and one human walking a loop around the middle.
fn add_bay(cfg: &mut ScenarioConfig, ox: i32, oy: i32) {
    cfg.trucks.push(TruckConfig {
        min: [ox + 1100, oy + 100],
        max: [ox + 2100, oy + 500],
        loading_edge: Edge::North,
        zone_depth: 300,
    });
    cfg.boxes.push(BoxConfig { min: [ox + 150, oy + 1200], max: [ox + 700, oy + 1650], kind: BoxKind::Obstacle });
    cfg.boxes.push(BoxConfig { min: [ox + 1900, oy + 1300], max: [ox + 2350, oy + 1800], kind: BoxKind::Obstacle });
    for row in 0..3 {
        for col in 0..4 {
            cfg.stock.push([ox + 300 + 60 * col, oy + 2150 + 60 * row]);
        }
    }
    cfg.spawns.push([ox + 1250, oy + 1450]);
    cfg.humans.push(HumanRouteConfig {
        route: vec![[ox + 850, oy + 1100], [ox + 1750, oy + 1100], [ox + 1750, oy + 1950], [ox + 850, oy + 1950]],
    });
}

/// Bays in rows of up to eight, centred along the south wall, with one moving machine
/// (an AGV) per row shuttling through the bays between the trucks and the racks.
fn bays(n: usize) -> ScenarioConfig {
    let mut cfg = ScenarioConfig::default();
    let cols = n.min(BAYS_PER_ROW) as i32;
    let x0 = (cfg.floor.width - cols * BAY) / 2;
    for i in 0..n {
        let (row, col) = ((i / BAYS_PER_ROW) as i32, (i % BAYS_PER_ROW) as i32);
        add_bay(&mut cfg, x0 + col * BAY, row * BAY);
    }
    for row in 0..n.div_ceil(BAYS_PER_ROW) as i32 {
        let y = row * BAY + 880;
        cfg.machines.push(MachineConfig { size: [300, 150], from: [x0 + 100, y], to: [x0 + cols * BAY - 400, y], speed: 10 });
    }
    cfg
}

/// The paper's factory: `n` bays along the loading dock, and the rest of the 200 m × 200 m
/// floor taken by heavy machinery, pillars, an overhead crane's footprint and walkways.
fn paper(n: usize) -> ScenarioConfig {
    let mut cfg = bays(n);
    for i in 0..4 {
        let x = 2500 + i * 4200;
        cfg.boxes.push(BoxConfig { min: [x, 9000], max: [x + 2000, 11_000], kind: BoxKind::HeavyMachine });
    }
    for i in 0..6 {
        let x = 2000 + i * 3200;
        cfg.boxes.push(BoxConfig { min: [x, 5000], max: [x + 100, 5100], kind: BoxKind::Obstacle });
        cfg.boxes.push(BoxConfig { min: [x, 14_000], max: [x + 100, 14_100], kind: BoxKind::Obstacle });
    }
    cfg.machines.push(MachineConfig { size: [600, 400], from: [1000, 12_500], to: [18_000, 12_500], speed: 15 });
    cfg.humans.push(HumanRouteConfig { route: vec![[1000, 4000], [19_000, 4000], [19_000, 7500], [1000, 7500]] });
    cfg.humans.push(HumanRouteConfig { route: vec![[3000, 16_000], [17_000, 16_000], [17_000, 18_500], [3000, 18_500]] });
    cfg
}

/// The scalable factory: `n` bays in rows of eight filling the floor from the south.
fn factory(n: usize) -> ScenarioConfig {
    bays(n)
}

/// `n` bays on a seeded random subset of the 8 × 8 bay grid, plus random obstacles and
/// walkways in the free grid squares.
fn random(n: usize, seed: u32) -> ScenarioConfig {
    let mut rng = Sequence::new(seed, STREAM_LAYOUT);
    let mut squares: Vec<usize> = (0..64).collect();
    for i in (1..squares.len()).rev() {
        squares.swap(i, rng.next_u32() as usize % (i + 1));
    }
    let (used, free) = squares.split_at(n);
    let mut cfg = ScenarioConfig::default();
    let mut used = used.to_vec();
    used.sort_unstable();
    for &s in &used {
        add_bay(&mut cfg, (s % 8) as i32 * BAY, (s / 8) as i32 * BAY);
    }
    for &s in free.iter().take(12) {
        let (ox, oy) = ((s % 8) as i32 * BAY, (s / 8) as i32 * BAY);
        let w = rng.range_i32(300, 1500);
        let h = rng.range_i32(300, 1500);
        let x = ox + rng.range_i32(200, BAY - 200 - w);
        let y = oy + rng.range_i32(200, BAY - 200 - h);
        let kind = if rng.next_u32() % 2 == 0 { BoxKind::Obstacle } else { BoxKind::HeavyMachine };
        cfg.boxes.push(BoxConfig { min: [x, y], max: [x + w, y + h], kind });
    }
    cfg
}

/// Reads a built-in name or a TOML file path, validates and compiles it.
pub fn load(name_or_path: &str, seed: u32) -> anyhow::Result<Scenario> {
    let cfg = match ScenarioConfig::builtin(name_or_path, seed)? {
        Some(cfg) => cfg,
        None => {
            let path = Path::new(name_or_path);
            if !path.exists() {
                anyhow::bail!(
                    "unknown scenario `{name_or_path}`: not a built-in (paper-1, paper-4, paper-6, factory-N, random-N) and no such file"
                );
            }
            let text = std::fs::read_to_string(path)
                .map_err(|e| anyhow::anyhow!("cannot read scenario file {}: {e}", path.display()))?;
            ScenarioConfig::from_toml(&text, &path.display().to_string())?
        }
    };
    Ok(Scenario::compile(cfg, seed)?)
}

impl Scenario {
    pub fn lifters(&self) -> usize {
        self.spawns.len()
    }
    pub fn obs_len(&self) -> usize {
        self.params.obs_len as usize
    }
    /// Number of discrete actions (4, or 5 with "stay"); continuous actions have 2 dims.
    pub fn action_dim(&self) -> usize {
        match self.config.actions.kind {
            ActionKind::Continuous => 2,
            ActionKind::Discrete => 4 + self.config.actions.stay as usize,
        }
    }

    /// Validates `cfg` and compiles it; `seed` becomes the seed of every counter-based draw.
    pub fn compile(cfg: ScenarioConfig, seed: u32) -> Result<Self, ScenarioError> {
        validate(&cfg)?;
        let v = |p: [i32; 2]| Vec2i { x: p[0], y: p[1] };
        let boxes: Vec<StaticBox> = cfg
            .boxes
            .iter()
            .map(|b| StaticBox {
                x0: b.min[0],
                y0: b.min[1],
                x1: b.max[0],
                y1: b.max[1],
                kind: match b.kind {
                    BoxKind::Obstacle => BOX_OBSTACLE,
                    BoxKind::HeavyMachine => BOX_HEAVY_MACHINE,
                },
            })
            .collect();
        let trucks: Vec<Truck> = cfg.trucks.iter().map(truck).collect();
        let machines = cfg
            .machines
            .iter()
            .map(|m| MachinePath {
                w: m.size[0],
                h: m.size[1],
                ax: m.from[0],
                ay: m.from[1],
                bx: m.to[0],
                by: m.to[1],
                length: (m.to[0] - m.from[0]).abs() + (m.to[1] - m.from[1]).abs(),
                speed: m.speed,
            })
            .collect();
        let mut routes = vec![];
        let mut waypoints = vec![];
        for h in &cfg.humans {
            routes.push(HumanRoute { first: waypoints.len() as u32, count: h.route.len() as u32 });
            waypoints.extend(h.route.iter().copied().map(v));
        }
        let n = cfg.spawns.len() as u32;
        let o = &cfg.observations;
        let r = &cfg.rewards;
        let params = Params {
            floor_w: cfg.floor.width,
            floor_h: cfg.floor.height,
            lifter_radius: cfg.lifter.radius,
            lifter_speed: cfg.lifter.speed,
            human_radius: cfg.human.radius,
            human_speed: cfg.human.speed,
            brick_half: 20,
            pick_reach: cfg.lifter.pick_reach,
            lifters: n,
            humans: cfg.humans.len() as u32,
            machines: cfg.machines.len() as u32,
            boxes: cfg.boxes.len() as u32,
            trucks: cfg.trucks.len() as u32,
            bricks: cfg.collection_per_lifter * n,
            stock_slots: cfg.stock.len() as u32,
            scheduled_faults: cfg.faults.scheduled.len() as u32,
            max_steps: cfg.max_steps,
            neighbour_slots: o.neighbour_slots,
            rays: o.rays,
            ray_length: o.ray_length,
            obs_len: obs_len(o.neighbour_slots, o.rays),
            partitions: cfg.partitions as u32,
            stay_action: cfg.actions.stay as u32,
            continuous: (cfg.actions.kind == ActionKind::Continuous) as u32,
            spawn_jitter: cfg.lifter.spawn_jitter,
            human_pause_threshold: probability_threshold(cfg.human.pause_probability),
            human_pause_min: cfg.human.pause_min_steps,
            human_pause_max: cfg.human.pause_max_steps,
            fault_threshold: probability_threshold(cfg.faults.rate),
            repair_steps: cfg.faults.repair_steps,
            seed,
            factories: 0,
            reward_wall: r.wall,
            reward_lifter: r.lifter,
            reward_human: r.human,
            reward_truck: r.truck,
            reward_obstacle: r.obstacle,
            reward_pick: r.pick,
            reward_drop: r.drop,
            reward_collection: r.collection,
        };
        let ray_dirs = (0..o.rays)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / o.rays as f64;
                // Snap the 1e-17 residue of cos(π/2) to an exact axis-parallel ray.
                let snap = |v: f64| if v.abs() < 1e-9 { 0.0 } else { v };
                let (dx, dy) = (snap(a.cos()), snap(a.sin()));
                let inv = |v: f64| if v == 0.0 { 0.0 } else { (1.0 / v) as f32 };
                [dx as f32, dy as f32, inv(dx), inv(dy)]
            })
            .collect();
        let (fw, fh) = (cfg.floor.width, cfg.floor.height);
        Ok(Scenario {
            move_grid: SolidGrid::new(fw, fh, &boxes, &trucks, cfg.lifter.radius),
            ray_grid: SolidGrid::new(fw, fh, &boxes, &trucks, o.ray_length),
            params,
            boxes,
            trucks,
            machines,
            routes,
            waypoints,
            stock: cfg.stock.iter().copied().map(v).collect(),
            spawns: cfg.spawns.iter().copied().map(v).collect(),
            faults: cfg
                .faults
                .scheduled
                .iter()
                .map(|f| ScheduledFault { lifter: f.lifter, step: f.step, repair_after: f.repair_after })
                .collect(),
            ray_dirs,
            config: cfg,
        })
    }

    /// A copy that differs only in its RNG seed.
    pub fn with_seed(&self, seed: u32) -> Self {
        let mut s = self.clone();
        s.params.seed = seed;
        s
    }
}

fn truck(t: &TruckConfig) -> Truck {
    let [x0, y0] = t.min;
    let [x1, y1] = t.max;
    let d = t.zone_depth;
    let (zx0, zy0, zx1, zy1) = match t.loading_edge {
        Edge::North => (x0, y1, x1, y1 + d),
        Edge::South => (x0, y0 - d, x1, y0),
        Edge::East => (x1, y0, x1 + d, y1),
        Edge::West => (x0 - d, y0, x0, y1),
    };
    Truck { x0, y0, x1, y1, zone_x0: zx0, zone_y0: zy0, zone_x1: zx1, zone_y1: zy1 }
}

fn validate(cfg: &ScenarioConfig) -> Result<(), ScenarioError> {
    let fw = cfg.floor.width;
    let fh = cfg.floor.height;
    for (field, v) in [("floor.width", fw), ("floor.height", fh)] {
        if !(1000..=MAX_FLOOR_CM).contains(&v) {
            return Err(bad(field, format!("{v} is outside 1000..={MAX_FLOOR_CM} cm")));
        }
    }
    let positive = |field: &str, v: i32, max: i32| {
        if (1..=max).contains(&v) { Ok(()) } else { Err(bad(field, format!("{v} is outside 1..={max}"))) }
    };
    positive("lifter.radius", cfg.lifter.radius, 500)?;
    positive("lifter.speed", cfg.lifter.speed, cfg.lifter.radius)?;
    positive("human.radius", cfg.human.radius, 500)?;
    positive("human.speed", cfg.human.speed, cfg.human.radius)?;
    if !(0..=1000).contains(&cfg.lifter.pick_reach) {
        return Err(bad("lifter.pick_reach", format!("{} is outside 0..=1000", cfg.lifter.pick_reach)));
    }
    if !(0..=1000).contains(&cfg.lifter.spawn_jitter) {
        return Err(bad("lifter.spawn_jitter", format!("{} is outside 0..=1000", cfg.lifter.spawn_jitter)));
    }
    if !(0.0..=1.0).contains(&cfg.human.pause_probability) {
        return Err(bad("human.pause_probability", "must be within 0..=1"));
    }
    if cfg.human.pause_min_steps > cfg.human.pause_max_steps {
        return Err(bad("human.pause_min_steps", "must not exceed human.pause_max_steps"));
    }
    if cfg.max_steps == 0 {
        return Err(bad("max_steps", "must be at least 1"));
    }
    if cfg.collection_per_lifter == 0 {
        return Err(bad("collection_per_lifter", "must be at least 1"));
    }
    let o = &cfg.observations;
    if o.neighbour_slots > MAX_NEIGHBOUR_SLOTS {
        return Err(bad("observations.neighbour_slots", format!("{} exceeds {MAX_NEIGHBOUR_SLOTS}", o.neighbour_slots)));
    }
    if !(1..=MAX_RAYS).contains(&o.rays) {
        return Err(bad("observations.rays", format!("{} is outside 1..={MAX_RAYS}", o.rays)));
    }
    positive("observations.ray_length", o.ray_length, MAX_FLOOR_CM)?;
    for (name, r) in [
        ("wall", cfg.rewards.wall),
        ("lifter", cfg.rewards.lifter),
        ("human", cfg.rewards.human),
        ("truck", cfg.rewards.truck),
        ("obstacle", cfg.rewards.obstacle),
        ("pick", cfg.rewards.pick),
        ("drop", cfg.rewards.drop),
        ("collection", cfg.rewards.collection),
    ] {
        if !r.is_finite() {
            return Err(bad(format!("rewards.{name}"), "must be a finite number"));
        }
    }
    if !(0.0..=1.0).contains(&cfg.faults.rate) {
        return Err(bad("faults.rate", "must be within 0..=1"));
    }
    let n = cfg.spawns.len();
    if !(1..=MAX_LIFTERS as usize).contains(&n) {
        return Err(bad("spawns", format!("{n} lifters; there must be 1..={MAX_LIFTERS}")));
    }
    for (i, f) in cfg.faults.scheduled.iter().enumerate() {
        if f.lifter as usize >= n {
            return Err(bad(format!("faults.scheduled[{i}].lifter"), format!("{} but there are {n} lifters", f.lifter)));
        }
    }
    let inside = |p: [i32; 2], margin: i32| {
        p[0] >= margin && p[1] >= margin && p[0] <= fw - margin && p[1] <= fh - margin
    };
    let mut solid: Vec<(String, StaticBox)> = vec![];
    for (i, b) in cfg.boxes.iter().enumerate() {
        check_box(&format!("boxes[{i}]"), b.min, b.max, fw, fh)?;
        solid.push((format!("boxes[{i}]"), StaticBox { x0: b.min[0], y0: b.min[1], x1: b.max[0], y1: b.max[1], kind: 0 }));
    }
    for (i, t) in cfg.trucks.iter().enumerate() {
        check_box(&format!("trucks[{i}]"), t.min, t.max, fw, fh)?;
        positive(&format!("trucks[{i}].zone_depth"), t.zone_depth, 2000)?;
        solid.push((format!("trucks[{i}]"), StaticBox { x0: t.min[0], y0: t.min[1], x1: t.max[0], y1: t.max[1], kind: 0 }));
    }
    if cfg.trucks.is_empty() {
        return Err(bad("trucks", "a factory needs at least one truck"));
    }
    let zones: Vec<Truck> = cfg.trucks.iter().map(truck).collect();
    for (i, z) in zones.iter().enumerate() {
        let zone_box = StaticBox { x0: z.zone_x0, y0: z.zone_y0, x1: z.zone_x1, y1: z.zone_y1, kind: 0 };
        if z.zone_x0 < 0 || z.zone_y0 < 0 || z.zone_x1 > fw || z.zone_y1 > fh {
            return Err(bad(format!("trucks[{i}].loading_edge"), "the drop zone in front of it leaves the floor"));
        }
        if let Some((name, _)) = solid.iter().find(|(_, b)| boxes_overlap(b, &zone_box)) {
            if name != &format!("trucks[{i}]") {
                return Err(bad(format!("trucks[{i}].loading_edge"), format!("the drop zone overlaps {name}")));
            }
        }
    }
    let r = cfg.lifter.radius;
    let j = cfg.lifter.spawn_jitter;
    // A jittered spawn moves at most j√2 < 1.5 j from its point.
    let spawn_r = r + (3 * j + 1) / 2;
    for (i, s) in cfg.spawns.iter().enumerate() {
        let field = format!("spawns[{i}]");
        if !inside(*s, spawn_r) {
            return Err(bad(field, format!("{s:?} is closer than {spawn_r} cm (radius + jitter) to a wall")));
        }
        if let Some((name, _)) = solid.iter().find(|(_, b)| circle_overlaps_box(s[0], s[1], spawn_r, b)) {
            return Err(bad(field, format!("{s:?} overlaps {name} within radius + jitter")));
        }
        for (k, t) in cfg.spawns[..i].iter().enumerate() {
            let (dx, dy) = ((s[0] - t[0]) as i64, (s[1] - t[1]) as i64);
            if dx * dx + dy * dy < (2 * spawn_r as i64).pow(2) {
                return Err(bad(field, format!("is closer than {} cm to spawns[{k}]", 2 * spawn_r)));
            }
        }
    }
    let bricks = cfg.collection_per_lifter as usize * n;
    if cfg.stock.len() < bricks {
        return Err(bad(
            "stock",
            format!("{} slots for {bricks} bricks (collection_per_lifter × lifters)", cfg.stock.len()),
        ));
    }
    for (i, p) in cfg.stock.iter().enumerate() {
        let field = format!("stock[{i}]");
        if !inside(*p, 0) {
            return Err(bad(field, format!("{p:?} is off the floor")));
        }
        if let Some((name, _)) = solid.iter().find(|(_, b)| circle_overlaps_box(p[0], p[1], r, b)) {
            return Err(bad(field, format!("{p:?} is within a lifter's radius of {name}, so no lifter can reach it")));
        }
    }
    for (i, m) in cfg.machines.iter().enumerate() {
        let field = format!("machines[{i}]");
        if m.size[0] <= 0 || m.size[1] <= 0 {
            return Err(bad(format!("{field}.size"), "both sides must be positive"));
        }
        if m.from[0] != m.to[0] && m.from[1] != m.to[1] {
            return Err(bad(format!("{field}.to"), "the lane must be axis-aligned (same x or same y as `from`)"));
        }
        positive(&format!("{field}.speed"), m.speed, 200)?;
        let lane = StaticBox {
            x0: m.from[0].min(m.to[0]),
            y0: m.from[1].min(m.to[1]),
            x1: m.from[0].max(m.to[0]) + m.size[0],
            y1: m.from[1].max(m.to[1]) + m.size[1],
            kind: 0,
        };
        if lane.x0 < 0 || lane.y0 < 0 || lane.x1 > fw || lane.y1 > fh {
            return Err(bad(field, "its lane leaves the floor"));
        }
        if let Some((name, _)) = solid.iter().find(|(_, b)| boxes_overlap(b, &lane)) {
            return Err(bad(field, format!("its lane crosses {name}")));
        }
        if let Some(k) = cfg.spawns.iter().position(|s| circle_overlaps_box(s[0], s[1], spawn_r, &lane)) {
            return Err(bad(field, format!("its lane crosses spawns[{k}] (radius + jitter)")));
        }
    }
    let hr = cfg.human.radius;
    let lanes: Vec<StaticBox> = cfg
        .machines
        .iter()
        .map(|m| StaticBox {
            x0: m.from[0].min(m.to[0]),
            y0: m.from[1].min(m.to[1]),
            x1: m.from[0].max(m.to[0]) + m.size[0],
            y1: m.from[1].max(m.to[1]) + m.size[1],
            kind: 0,
        })
        .collect();
    for (i, h) in cfg.humans.iter().enumerate() {
        let field = format!("humans[{i}].route");
        if h.route.len() < 2 {
            return Err(bad(field, "needs at least two waypoints"));
        }
        for (w, p) in h.route.iter().enumerate() {
            if !inside(*p, hr) {
                return Err(bad(format!("{field}[{w}]"), format!("{p:?} is closer than the human radius to a wall")));
            }
            if let Some(k) = cfg.spawns.iter().position(|s| {
                let (dx, dy) = ((s[0] - p[0]) as i64, (s[1] - p[1]) as i64);
                dx * dx + dy * dy < ((spawn_r + hr) as i64).pow(2)
            }) {
                return Err(bad(format!("{field}[{w}]"), format!("{p:?} is within reach of spawns[{k}]")));
            }
            let q = h.route[(w + 1) % h.route.len()];
            if let Some((name, _)) = solid.iter().find(|(_, b)| segment_circle_overlaps_box(*p, q, hr, b)) {
                return Err(bad(format!("{field}[{w}]"), format!("the walk from {p:?} to {q:?} enters {name}")));
            }
            // A human and a machine that meet head-on would each wait for the other forever.
            if let Some(m) = lanes.iter().position(|b| segment_circle_overlaps_box(*p, q, hr, b)) {
                return Err(bad(format!("{field}[{w}]"), format!("the walk from {p:?} to {q:?} crosses the lane of machines[{m}]")));
            }
        }
    }
    Ok(())
}

fn check_box(field: &str, min: [i32; 2], max: [i32; 2], fw: i32, fh: i32) -> Result<(), ScenarioError> {
    if min[0] >= max[0] || min[1] >= max[1] {
        return Err(bad(format!("{field}.max"), format!("{max:?} must exceed min {min:?} on both axes")));
    }
    if min[0] < 0 || min[1] < 0 || max[0] > fw || max[1] > fh {
        return Err(bad(field, format!("{min:?}..{max:?} leaves the {fw} × {fh} floor")));
    }
    Ok(())
}

fn boxes_overlap(a: &StaticBox, b: &StaticBox) -> bool {
    a.x0 < b.x1 && b.x0 < a.x1 && a.y0 < b.y1 && b.y0 < a.y1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_compile() {
        for name in ["paper-1", "paper-4", "paper-6", "factory-1", "factory-13", "factory-64", "random-6", "random-64"] {
            let s = load(name, 3).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(s.lifters() >= 1, "{name}");
        }
        assert_eq!(load("factory-64", 0).unwrap().lifters(), 64);
        assert_eq!(load("paper-6", 0).unwrap().lifters(), 6);
    }

    #[test]
    fn unknown_names_and_counts_are_rejected() {
        let e = load("factory-65", 0).unwrap_err().to_string();
        assert!(e.contains("1..=64"), "{e}");
        let e = load("nonsense", 0).unwrap_err().to_string();
        assert!(e.contains("unknown scenario `nonsense`"), "{e}");
    }

    fn one_bay_toml(extra: &str) -> String {
        format!(
            r#"
spawns = [[1250, 1400]]
stock = [[1200, 2100], [1260, 2100], [1320, 2100]]
collection_per_lifter = 3
{extra}
[[trucks]]
min = [750, 100]
max = [1750, 500]
loading_edge = "north"
"#
        )
    }

    #[test]
    fn the_documented_example_loads() {
        let doc = include_str!("../docs/scenarios.md");
        let start = doc.find("```toml\n").expect("a toml block") + 8;
        let end = start + doc[start..].find("```").expect("closed");
        let cfg = ScenarioConfig::from_toml(&doc[start..end], "docs/scenarios.md").unwrap();
        let s = Scenario::compile(cfg, 0).unwrap();
        assert_eq!((s.lifters(), s.machines.len(), s.faults.len()), (1, 1, 1));
    }

    #[test]
    fn a_small_file_loads() {
        let cfg = ScenarioConfig::from_toml(&one_bay_toml(""), "t.toml").unwrap();
        let s = Scenario::compile(cfg, 1).unwrap();
        assert_eq!(s.params.bricks, 3);
        assert_eq!(s.trucks[0].zone_y1, 800);
    }

    #[test]
    fn bad_files_name_the_field() {
        let e = ScenarioConfig::from_toml(&one_bay_toml("colour = 3"), "t.toml").unwrap_err().to_string();
        assert!(e.contains("unknown field `colour`") && e.contains("line"), "{e}");
        assert!(!e.contains('\n'), "one line: {e}");
        let e = ScenarioConfig::from_toml(&one_bay_toml("max_steps = \"long\""), "t.toml").unwrap_err().to_string();
        assert!(e.contains("line 5"), "{e}");

        let check = |extra: &str, field: &str| {
            let cfg = ScenarioConfig::from_toml(&one_bay_toml(extra), "t.toml").unwrap();
            let e = Scenario::compile(cfg, 0).unwrap_err();
            assert_eq!(e.field, field, "{extra}: {e}");
        };
        check("[floor]\nwidth = 50", "floor.width");
        check("[[boxes]]\nmin = [10, 10]\nmax = [5, 20]", "boxes[0].max");
        check("[[boxes]]\nmin = [1100, 1300]\nmax = [1400, 1500]", "spawns[0]");
        check("[observations]\nrays = 0", "observations.rays");
        check("[[faults.scheduled]]\nlifter = 3\nstep = 10", "faults.scheduled[0].lifter");
        check("[[machines]]\nsize = [100, 100]\nfrom = [0, 0]\nto = [500, 500]", "machines[0].to");
        check("[[humans]]\nroute = [[100, 100], [100, 900]]\n[[boxes]]\nmin = [50, 400]\nmax = [300, 500]", "humans[0].route[0]");
        check("[[humans]]\nroute = [[100, 1000], [2400, 1000]]\n[[machines]]\nsize = [300, 150]\nfrom = [100, 880]\nto = [2000, 880]", "humans[0].route[0]");
        let mut cfg = ScenarioConfig::from_toml(&one_bay_toml(""), "t.toml").unwrap();
        cfg.collection_per_lifter = 4;
        assert_eq!(Scenario::compile(cfg, 0).unwrap_err().field, "stock");
    }
}

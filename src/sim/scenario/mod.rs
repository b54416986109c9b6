//! Scenarios: the factory layout and every tunable of the factory
//! (docs/architecture.md#the-factory), as a TOML-readable
//! configuration ([`ScenarioConfig`], `config.rs`; the built-in layouts in `builtin.rs`,
//! checked by `validate.rs`) and its compiled form ([`Scenario`]): the flat arrays and
//! [`Params`] that both simulation paths read.

mod builtin;
mod config;
mod validate;

pub use builtin::BAY;
pub use config::*;

use crate::sim::consts::*;
use crate::sim::geometry::SolidGrid;
use crate::sim::layout::*;
use crate::sim::rng::probability_threshold;
use std::path::Path;

/// The scenario's arrays that the rules read, each a GPU buffer of the same name. The
/// table names the [`Scenario`] field and its element type; a missing field does not
/// compile, and every `match` over [`SceneArray`] is exhaustive.
macro_rules! scene_arrays {
    ($($variant:ident $field:ident : $ty:ty;)*) => {
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum SceneArray {
            $($variant),*
        }

        impl SceneArray {
            pub const ALL: &'static [SceneArray] = &[$(SceneArray::$variant),*];

            /// The [`Scenario`] field's name (the WGSL global's, too).
            pub fn name(self) -> &'static str {
                match self {
                    $(SceneArray::$variant => stringify!($field)),*
                }
            }

            pub fn shape(self) -> Shape {
                match self {
                    $(SceneArray::$variant => <$ty as Element>::SHAPE),*
                }
            }

            pub fn element_bytes(self) -> usize {
                match self {
                    $(SceneArray::$variant => std::mem::size_of::<$ty>()),*
                }
            }
        }

        impl Scenario {
            /// The bytes of one of the scenario's arrays.
            pub fn array_bytes(&self, a: SceneArray) -> &[u8] {
                match a {
                    $(SceneArray::$variant => bytemuck::cast_slice::<$ty, u8>(self.$field.as_ref())),*
                }
            }
        }
    };
}

scene_arrays! {
    Boxes boxes: StaticBox;
    Trucks trucks: Truck;
    Machines machines: MachinePath;
    Routes routes: HumanRoute;
    Waypoints waypoints: Vec2i;
    Stock stock: Vec2i;
    Spawns spawns: Vec2i;
    Faults faults: ScheduledFault;
    RayDirs ray_dirs: [f32; 4];
    MoveGrid move_grid: u32;
    MaskGrid mask_grid: u32;
    RayGrid ray_grid: u32;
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
    /// Per ray: direction (dx, dy), in the fixed point of `RAY_DIR_ONE`, and its
    /// reciprocals (0 for an axis the ray does not move along), computed once on the host
    /// so both paths use the same bits.
    pub ray_dirs: Vec<[f32; 4]>,
    /// Static solids near each point, for lifter moves (`resolve_moves`; see [`SolidGrid`]).
    pub move_grid: SolidGrid,
    /// Static solids within a decision's move of each point, for `mask_moves`.
    pub mask_grid: SolidGrid,
    /// Static solids within ray range of each point, for `cast_rays`.
    pub ray_grid: SolidGrid,
}

/// Reads a built-in name or a TOML file path, validates and compiles it.
pub fn load(name_or_path: &str, seed: u32) -> anyhow::Result<Scenario> {
    let cfg = match ScenarioConfig::builtin(name_or_path, seed)? {
        Some(cfg) => cfg,
        None => {
            let path = Path::new(name_or_path);
            if !path.exists() {
                anyhow::bail!(
                    "unknown scenario `{name_or_path}`: not a built-in (shared-N, paper-1, paper-4, paper-6, factory-N, random-N) and no such file"
                );
            }
            let text = std::fs::read_to_string(path)
                .map_err(|e| anyhow::anyhow!("cannot read scenario file {}: {e}", path.display()))?;
            let origin = path.display().to_string();
            match based_on(&text, &origin)? {
                Some((base, overrides)) => {
                    let stem = path.file_stem().map_or_else(|| origin.clone(), |s| s.to_string_lossy().to_string());
                    over_builtin(&base, overrides, &stem, &origin, seed)?
                }
                None => ScenarioConfig::from_toml(&text, &origin)?,
            }
        }
    };
    Ok(Scenario::compile(cfg, seed)?)
}

/// A scenario file's `base = "<built-in>"` and the rest of its table, if it names one.
fn based_on(text: &str, origin: &str) -> anyhow::Result<Option<(String, toml::Table)>> {
    let Ok(mut table) = text.parse::<toml::Table>() else { return Ok(None) };
    match table.remove("base") {
        None => Ok(None),
        Some(toml::Value::String(base)) => Ok(Some((base, table))),
        Some(other) => anyhow::bail!("scenario file {origin}: `base` must name a built-in scenario, not {other}"),
    }
}

/// The built-in `base` with the file's values laid over it: a table replaces the fields it
/// names, any other value (arrays too) replaces the built-in's whole. Unnamed, the result
/// is named after the file.
fn over_builtin(
    base: &str,
    overrides: toml::Table,
    stem: &str,
    origin: &str,
    seed: u32,
) -> anyhow::Result<ScenarioConfig> {
    let builtin = ScenarioConfig::builtin(base, seed)?
        .ok_or_else(|| anyhow::anyhow!("scenario file {origin}: `base = \"{base}\"` is not a built-in scenario"))?;
    let named = overrides.contains_key("name");
    let mut merged = toml::Table::try_from(&builtin)?;
    fn lay(into: &mut toml::Table, over: toml::Table) {
        for (k, v) in over {
            match (into.get_mut(&k), v) {
                (Some(toml::Value::Table(a)), toml::Value::Table(b)) => lay(a, b),
                (_, v) => {
                    into.insert(k, v);
                }
            }
        }
    }
    lay(&mut merged, overrides);
    let mut cfg: ScenarioConfig = merged
        .try_into()
        .map_err(|e: toml::de::Error| anyhow::anyhow!("scenario file {origin}: {}", e.message().replace('\n', " ")))?;
    if !named {
        cfg.name = stem.to_string();
    }
    Ok(cfg)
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
        validate::validate(&cfg)?;
        let v = |p: [i32; 2]| Vec2i { x: p[0], y: p[1] };
        let boxes: Vec<StaticBox> = cfg.boxes.iter().map(static_box).collect();
        let trucks: Vec<Truck> = cfg.trucks.iter().map(truck).collect();
        let mut routes = vec![];
        let mut waypoints = vec![];
        for h in &cfg.humans {
            routes.push(HumanRoute { first: waypoints.len() as u32, count: h.route.len() as u32 });
            waypoints.extend(h.route.iter().copied().map(v));
        }
        let (fw, fh) = (cfg.floor.width, cfg.floor.height);
        Ok(Scenario {
            move_grid: SolidGrid::new(fw, fh, &boxes, &trucks, cfg.lifter.radius),
            mask_grid: SolidGrid::new(
                fw,
                fh,
                &boxes,
                &trucks,
                cfg.lifter.radius + cfg.decision_period as i32 * cfg.lifter.speed,
            ),
            ray_grid: SolidGrid::new(fw, fh, &boxes, &trucks, cfg.observations.ray_length),
            params: params(&cfg, seed),
            boxes,
            trucks,
            machines: cfg.machines.iter().map(machine_path).collect(),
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
            ray_dirs: ray_dirs(cfg.observations.rays),
            config: cfg,
        })
    }

    /// The rectangle (x0, y0, x1, y1) of solid `id` of the broad-phase grids
    /// ([`SolidGrid`]): box `id` below the number of boxes, truck `id - boxes` above.
    #[inline]
    pub fn solid_rect(&self, id: u32) -> (i32, i32, i32, i32) {
        match self.boxes.get(id as usize) {
            Some(b) => (b.x0, b.y0, b.x1, b.y1),
            None => {
                let t = &self.trucks[id as usize - self.boxes.len()];
                (t.x0, t.y0, t.x1, t.y1)
            }
        }
    }

    /// A copy that differs only in its RNG seed.
    pub fn with_seed(&self, seed: u32) -> Self {
        let mut s = self.clone();
        s.params.seed = seed;
        s
    }
}

pub(super) fn truck(t: &TruckConfig) -> Truck {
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

/// Everything about a scenario that is a single number.
fn params(cfg: &ScenarioConfig, seed: u32) -> Params {
    let n = cfg.spawns.len() as u32;
    let o = &cfg.observations;
    let r = &cfg.rewards;
    Params {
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
        decision_period: cfg.decision_period,
        yield_patience: cfg.yield_patience,
        per_contact: (cfg.collision_penalty == CollisionPenalty::PerContact) as u32,
        restock_on_delivery: (cfg.restock == Restock::OnDelivery) as u32,
    }
}

/// Per ray: direction (dx, dy) and its reciprocals, evenly spaced over 360°. The components
/// are rounded to multiples of 1 / `RAY_DIR_ONE` (a 15-bit fixed point, at most 3e-5 off a
/// unit vector), so that `ray_circle` can read them as exact integers.
pub(crate) fn ray_dirs(rays: u32) -> Vec<[f32; 4]> {
    let one = RAY_DIR_ONE as f64;
    (0..rays)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / rays as f64;
            // `+ 0.0` turns the -0.0 that rounds from cos(3π/2) or sin(2π) into +0.0.
            let fixed = |v: f64| (v * one).round() / one + 0.0;
            let (dx, dy) = (fixed(a.cos()), fixed(a.sin()));
            let inv = |v: f64| if v == 0.0 { 0.0 } else { (1.0 / v) as f32 };
            [dx as f32, dy as f32, inv(dx), inv(dy)]
        })
        .collect()
}

fn static_box(b: &BoxConfig) -> StaticBox {
    let kind = match b.kind {
        BoxKind::Obstacle => BOX_OBSTACLE,
        BoxKind::HeavyMachine => BOX_HEAVY_MACHINE,
    };
    StaticBox { x0: b.min[0], y0: b.min[1], x1: b.max[0], y1: b.max[1], kind }
}

fn machine_path(m: &MachineConfig) -> MachinePath {
    MachinePath {
        w: m.size[0],
        h: m.size[1],
        ax: m.from[0],
        ay: m.from[1],
        bx: m.to[0],
        by: m.to[1],
        length: (m.to[0] - m.from[0]).abs() + (m.to[1] - m.from[1]).abs(),
        speed: m.speed,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_compile() {
        for name in ["paper-1", "paper-4", "paper-6", "factory-1", "factory-13", "factory-64", "random-6", "random-64"]
        {
            let s = load(name, 3).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(s.lifters() >= 1, "{name}");
        }
        assert_eq!(load("factory-64", 0).unwrap().lifters(), 64);
        assert_eq!(load("paper-6", 0).unwrap().lifters(), 6);
    }

    /// Every size of the shared floor is a valid layout: one station per lifter, all of
    /// them inside the one area, whatever N.
    #[test]
    fn every_shared_floor_compiles_on_one_area() {
        for n in 1..=MAX_LIFTERS as usize {
            let s = load(&format!("shared-{n}"), 0).unwrap_or_else(|e| panic!("shared-{n}: {e}"));
            assert_eq!((s.lifters(), s.trucks.len(), s.stock.len()), (n, n, 12 * n), "shared-{n}");
            assert_eq!((s.params.floor_w, s.params.floor_h), (builtin::SHARED_W, builtin::SHARED_H), "shared-{n}");
            // A lifter standing in a drop zone reaches no stock: every brick is a trip.
            let reach = (s.params.lifter_radius + s.params.pick_reach + 50) as i64;
            let gap = |lo: i32, hi: i32, v: i32| (lo - v).max(v - hi).max(0) as i64;
            for (k, p) in s.stock.iter().enumerate() {
                for (t, z) in s.trucks.iter().enumerate() {
                    let (gx, gy) = (gap(z.zone_x0, z.zone_x1, p.x), gap(z.zone_y0, z.zone_y1, p.y));
                    assert!(
                        gx * gx + gy * gy > reach * reach,
                        "shared-{n}: stock[{k}] {p:?} is within reach of truck {t}'s zone"
                    );
                }
            }
        }
    }

    /// A TOML file describes any built-in layout exactly, and a file with `base = "…"`
    /// changes a built-in by the fields it names.
    #[test]
    fn scenario_files_describe_and_change_the_builtins() {
        let shared = ScenarioConfig::builtin("shared-6", 0).unwrap().unwrap();
        let text = toml::to_string(&shared).unwrap();
        assert_eq!(ScenarioConfig::from_toml(&text, "shared-6.toml").unwrap(), shared, "the TOML round trip");
        let dir = std::env::temp_dir().join(format!("lifters-base-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = |name: &str, body: &str| {
            let p = dir.join(name);
            std::fs::write(&p, body).unwrap();
            p.display().to_string()
        };
        let per_step = file(
            "paper-6-per-step.toml",
            "base = \"paper-6\"\ncollision_penalty = \"per_step\"\n[lifter]\nspeed = 20\n",
        );
        let s = load(&per_step, 0).unwrap();
        let paper = load("paper-6", 0).unwrap();
        assert_eq!(
            (s.params.per_contact, s.params.lifter_speed, s.params.lifter_radius),
            (0, 20, paper.params.lifter_radius)
        );
        assert_eq!(
            (s.lifters(), s.config.name.as_str()),
            (6, "paper-6-per-step"),
            "the base's layout, the file's name"
        );
        let bad_base = file("b.toml", "base = \"paper-7\"\n");
        let e = format!("{:#}", load(&bad_base, 0).unwrap_err());
        assert!(e.contains("paper-7") && !e.contains('\n'), "{e}");
        let bad_field = file("c.toml", "base = \"shared-4\"\ncollision_penalty = \"never\"\n");
        let e = format!("{:#}", load(&bad_field, 0).unwrap_err());
        assert!(e.contains("c.toml") && e.contains("per_contact") && !e.contains('\n'), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn unknown_names_and_counts_are_rejected() {
        for bad in ["factory-65", "shared-0", "shared-65", "shared-x"] {
            let e = load(bad, 0).unwrap_err().to_string();
            assert!(e.contains("1..=64") && e.contains(bad) && !e.contains('\n'), "{e}");
        }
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
        let doc = include_str!("../../../docs/scenarios.md");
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
        check(
            "[[humans]]\nroute = [[100, 100], [100, 900]]\n[[boxes]]\nmin = [50, 400]\nmax = [300, 500]",
            "humans[0].route[0]",
        );
        check(
            "[[humans]]\nroute = [[100, 1000], [2400, 1000]]\n[[machines]]\nsize = [300, 150]\nfrom = [100, 880]\nto = [2000, 880]",
            "humans[0].route[0]",
        );
        let mut cfg = ScenarioConfig::from_toml(&one_bay_toml(""), "t.toml").unwrap();
        cfg.collection_per_lifter = 4;
        assert_eq!(Scenario::compile(cfg, 0).unwrap_err().field, "stock");
    }

    #[test]
    fn a_bad_collision_penalty_is_refused_naming_the_field_and_the_choices() {
        let e = ScenarioConfig::from_toml(&one_bay_toml(r#"collision_penalty = "sometimes""#), "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("collision_penalty") && e.contains("per_contact") && e.contains("per_step"), "{e}");
        assert!(!e.contains('\n'), "{e}");
        let per = |extra: &str| {
            let cfg = ScenarioConfig::from_toml(&one_bay_toml(extra), "t.toml").unwrap();
            Scenario::compile(cfg, 0).unwrap().params.per_contact
        };
        assert_eq!((per(""), per(r#"collision_penalty = "per_step""#)), (1, 0), "per_contact is the default");
    }

    #[test]
    fn a_bad_decision_period_is_refused_naming_the_field() {
        // A negative number does not even parse as a count; the line shows the field.
        let e = ScenarioConfig::from_toml(&one_bay_toml("decision_period = -5"), "t.toml").unwrap_err().to_string();
        assert!(e.contains("decision_period = -5") && !e.contains('\n'), "{e}");
        let compile = |extra: &str| {
            let cfg = ScenarioConfig::from_toml(&one_bay_toml(extra), "t.toml").unwrap();
            Scenario::compile(cfg, 0).map(|s| s.params.decision_period)
        };
        assert_eq!(compile("decision_period = 0").unwrap_err().field, "decision_period");
        assert_eq!(compile("decision_period = 21").unwrap_err().field, "decision_period");
        // Episodes end on a decision: 200 steps in decisions of 3 do not.
        let e = compile("decision_period = 3").unwrap_err();
        assert!(e.field == "max_steps" && e.reason.contains("multiple of decision_period 3"), "{e}");
        assert_eq!(compile("decision_period = 4").unwrap(), 4);
        assert_eq!(compile("yield_patience = 0").unwrap_err().field, "yield_patience");
        assert_eq!(compile("").unwrap(), 5, "ML-Agents' default period");
    }
}

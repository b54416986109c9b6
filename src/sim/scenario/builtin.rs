//! The built-in layouts: `paper-1`, `paper-4`, `paper-6` (the paper's agent counts),
//! `factory-N` (1 ≤ N ≤ 64, rows of up to eight work bays) and `random-N` (bays at seeded
//! random places among seeded random obstacles). See `docs/scenarios.md`.

use super::config::*;
use crate::sim::consts::{MAX_LIFTERS, STREAM_LAYOUT};
use crate::sim::rng::Sequence;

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
        cfg.machines.push(MachineConfig {
            size: [300, 150],
            from: [x0 + 100, y],
            to: [x0 + cols * BAY - 400, y],
            speed: 10,
        });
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
    cfg.humans
        .push(HumanRouteConfig { route: vec![[3000, 16_000], [17_000, 16_000], [17_000, 18_500], [3000, 18_500]] });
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
        let kind = if rng.next_u32().is_multiple_of(2) { BoxKind::Obstacle } else { BoxKind::HeavyMachine };
        cfg.boxes.push(BoxConfig { min: [x, y], max: [x + w, y + h], kind });
    }
    cfg
}

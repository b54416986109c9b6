//! The built-in layouts: `shared-N` (1 ≤ N ≤ 64 lifters sharing one work area whose
//! stations crowd closer as N grows), `paper-1`, `paper-4`, `paper-6` (the paper's agent
//! counts, one separate work bay each), `factory-N` (1 ≤ N ≤ 64, rows of up to eight work
//! bays) and `random-N` (bays at seeded random places among seeded random obstacles). See
//! `docs/scenarios.md`.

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
                if let Some(n) = count("shared-") {
                    shared(n?)
                } else if let Some(n) = count("factory-") {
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

/// The shared floor's size, cm: the stations' area (`SHARED_AREA_H` deep) and, north of
/// it, a strip of heavy machinery, an AGV lane and a walkway. The same for every N.
pub const SHARED_W: i32 = 6400;
pub const SHARED_H: i32 = 5600;
pub const SHARED_AREA_H: i32 = 4800;
/// A station's span (pallet to drop zone on each axis) is this fraction of its cell's
/// shorter side, but at least `SHARED_MIN_SPAN`: calibrated once, on shared-1, to the
/// paper's one-agent figure (docs/scenarios.md); every other N follows from the geometry.
const SHARED_SPAN_PER_CELL: f64 = 0.25;
const SHARED_MIN_SPAN: i32 = 400;

/// The stations' grid for `n` lifters: stations per row, south to north, as even as the
/// floor's aspect allows (cells about square).
pub fn shared_rows(n: usize) -> Vec<usize> {
    let aspect = SHARED_W as f64 / SHARED_AREA_H as f64;
    let cols = ((n as f64 * aspect).sqrt().round() as usize).clamp(1, n);
    let rows = n.div_ceil(cols);
    (0..rows).map(|r| n / rows + (r < n % rows) as usize).collect()
}

/// `n` lifters on one work area. The area is split into a grid of `n` cells, one station
/// each ([`add_station`]): a spawn point in the middle, a truck and its drop zone to one
/// side, a pallet of 8 bricks to the other, and 4 more bricks at the cell's edge where the
/// next cell of its row begins (the bricks §5 of the paper says agents hesitate over; a
/// cell alone in its row keeps all 12 on its pallet). Nothing walls the cells off: a brick
/// belongs to the nearest lifter wherever it lies, any lifter delivers to any truck, and
/// pillars stand at the cells' inner corners. North of the stations, heavy machines, an
/// AGV and two walking humans share the floor. As `n` grows the cells, and so every
/// station's pallet-to-truck trip, shrink.
fn shared(n: usize) -> ScenarioConfig {
    let mut cfg = ScenarioConfig { floor: Floor { width: SHARED_W, height: SHARED_H }, ..ScenarioConfig::default() };
    let rows = shared_rows(n);
    let h = SHARED_AREA_H / rows.len() as i32;
    for (r, &in_row) in rows.iter().enumerate() {
        let w = SHARED_W / in_row as i32;
        for k in 0..in_row {
            // Cells pair up facing each other, their trucks on the edge they share, so
            // that edge bricks lie between two trucks; a row's odd last cell faces east
            // and puts its edge bricks on its west edge, towards its neighbour's pallet.
            let facing = if k % 2 == 0 { Side::East } else { Side::West };
            let edge = match (in_row, facing) {
                (1, _) => None,
                (_, Side::East) if k + 1 == in_row => Some(Side::West),
                _ => Some(facing),
            };
            // Rows mirror too, so that no pallet lies just across a row's edge from a drop
            // zone: trucks south of the spawn points in even rows, north in odd ones.
            let south = if r % 2 == 0 { 1 } else { -1 };
            add_station(&mut cfg, [k as i32 * w, r as i32 * h], [w, h], [facing.sign(), south], edge);
        }
    }
    for x in [500, 2600, 4700] {
        cfg.boxes.push(BoxConfig { min: [x, 5350], max: [x + 1200, 5550], kind: BoxKind::HeavyMachine });
    }
    cfg.machines.push(MachineConfig { size: [300, 150], from: [100, 5100], to: [6000, 5100], speed: 10 });
    for (x0, x1) in [(200, 3100), (3300, 6200)] {
        cfg.humans.push(HumanRouteConfig { route: vec![[x0, 4900], [x1, 4900], [x1, 5000], [x0, 5000]] });
    }
    cfg
}

/// A side of a station's cell.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Side {
    East,
    West,
}

impl Side {
    /// +1 for east, −1 for west.
    fn sign(self) -> i32 {
        if self == Side::East { 1 } else { -1 }
    }
}

/// One station of the shared floor in the cell with lower-left corner (x0, y0) and size
/// w × h (see [`shared`]): its truck towards `[east, south]` (each ±1), its pallet the
/// other way on both axes, and its 4 edge bricks at the `edge` side (`None`: on the
/// pallet).
fn add_station(
    cfg: &mut ScenarioConfig,
    [x0, y0]: [i32; 2],
    [w, h]: [i32; 2],
    [f, south]: [i32; 2],
    edge: Option<Side>,
) {
    let (cx, cy) = (x0 + w / 2, y0 + h / 2);
    let span = ((SHARED_SPAN_PER_CELL * w.min(h) as f64) as i32).max(SHARED_MIN_SPAN);
    cfg.spawns.push([cx, cy]);
    // The drop zone, 2 m deep (a lifter's centre stays its radius off the truck, so 1.25 m
    // of it can hold one), is centred half a span south (or north) of the spawn point and
    // half a span east (or west), in front of a 0.8 m × 2 m truck loading from the spawn's
    // side; in a narrow cell the truck moves in so that it stays inside the cell.
    let (zx, zy) = (cx + f * (span / 2).min(w / 2 - 200), cy - south * span / 2);
    let (near, far) = (zx + f * 100, zx + f * 180);
    cfg.trucks.push(TruckConfig {
        min: [near.min(far), zy - 100],
        max: [near.max(far), zy + 100],
        loading_edge: if f > 0 { Edge::West } else { Edge::East },
        zone_depth: 200,
    });
    let mut pallet = |x: i32, y: i32, cols: i32, rows: i32| {
        for row in 0..rows {
            for col in 0..cols {
                cfg.stock.push([x + 60 * col - 30 * (cols - 1), y + 60 * row - 30 * (rows - 1)]);
            }
        }
    };
    let (px, py) = (cx - f * span / 2, cy + south * span / 2);
    match edge {
        None => pallet(px, py, 4, 3),
        Some(side) => {
            pallet(px, py, 4, 2);
            pallet(if side == Side::East { x0 + w - 130 } else { x0 + 130 }, py, 2, 2);
        }
    }
    if x0 > 0 && y0 > 0 {
        cfg.boxes.push(BoxConfig { min: [x0 - 30, y0 - 30], max: [x0 + 30, y0 + 30], kind: BoxKind::Obstacle });
    }
}

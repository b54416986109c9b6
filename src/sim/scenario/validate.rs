//! Checks of a [`ScenarioConfig`] before it is compiled: every error names the field and
//! the reason, and a scenario that passes can be stepped without any entity starting
//! inside a solid, any brick out of reach, or a human and a machine meeting head-on.

use super::config::*;
use super::truck;
use crate::sim::consts::*;
use crate::sim::geometry::{circle_overlaps_box, segment_circle_overlaps_box};
use crate::sim::layout::StaticBox;

/// The named solids (boxes and truck bodies) that spawns, stock, lanes and walks must avoid.
type Solids = Vec<(String, StaticBox)>;

pub(super) fn validate(cfg: &ScenarioConfig) -> Result<(), ScenarioError> {
    check_numbers(cfg)?;
    let solid = check_solids(cfg)?;
    check_trucks(cfg, &solid)?;
    check_spawns(cfg, &solid)?;
    check_stock(cfg, &solid)?;
    check_machines(cfg, &solid)?;
    check_humans(cfg, &solid)
}

fn within(field: &str, v: i32, lo: i32, hi: i32) -> Result<(), ScenarioError> {
    if (lo..=hi).contains(&v) { Ok(()) } else { Err(bad(field, format!("{v} is outside {lo}..={hi}"))) }
}

/// Sizes, speeds, probabilities, sensors, rewards and counts.
fn check_numbers(cfg: &ScenarioConfig) -> Result<(), ScenarioError> {
    for (field, v) in [("floor.width", cfg.floor.width), ("floor.height", cfg.floor.height)] {
        if !(1000..=MAX_FLOOR_CM).contains(&v) {
            return Err(bad(field, format!("{v} is outside 1000..={MAX_FLOOR_CM} cm")));
        }
    }
    within("lifter.radius", cfg.lifter.radius, 1, MAX_RADIUS_CM)?;
    within("lifter.speed", cfg.lifter.speed, 1, cfg.lifter.radius)?;
    within("human.radius", cfg.human.radius, 1, MAX_RADIUS_CM)?;
    within("human.speed", cfg.human.speed, 1, cfg.human.radius)?;
    within("lifter.pick_reach", cfg.lifter.pick_reach, 0, 1000)?;
    within("lifter.spawn_jitter", cfg.lifter.spawn_jitter, 0, 1000)?;
    if !(0.0..=1.0).contains(&cfg.human.pause_probability) {
        return Err(bad("human.pause_probability", "must be within 0..=1"));
    }
    if cfg.human.pause_min_steps > cfg.human.pause_max_steps {
        return Err(bad("human.pause_min_steps", "must not exceed human.pause_max_steps"));
    }
    if cfg.max_steps == 0 {
        return Err(bad("max_steps", "must be at least 1"));
    }
    if !(1..=MAX_DECISION_PERIOD).contains(&cfg.decision_period) {
        return Err(bad("decision_period", format!("{} is outside 1..={MAX_DECISION_PERIOD}", cfg.decision_period)));
    }
    if !cfg.max_steps.is_multiple_of(cfg.decision_period) {
        return Err(bad(
            "max_steps",
            format!(
                "{} is not a multiple of decision_period {}: episodes end on a decision",
                cfg.max_steps, cfg.decision_period
            ),
        ));
    }
    if cfg.yield_patience == 0 {
        return Err(bad("yield_patience", "must be at least 1"));
    }
    if cfg.collection_per_lifter == 0 {
        return Err(bad("collection_per_lifter", "must be at least 1"));
    }
    let o = &cfg.observations;
    if o.neighbour_slots > MAX_NEIGHBOUR_SLOTS {
        return Err(bad(
            "observations.neighbour_slots",
            format!("{} exceeds {MAX_NEIGHBOUR_SLOTS}", o.neighbour_slots),
        ));
    }
    if !(1..=MAX_RAYS).contains(&o.rays) {
        return Err(bad("observations.rays", format!("{} is outside 1..={MAX_RAYS}", o.rays)));
    }
    within("observations.ray_length", o.ray_length, 1, MAX_FLOOR_CM)?;
    let r = &cfg.rewards;
    let rewards = [
        ("wall", r.wall),
        ("lifter", r.lifter),
        ("human", r.human),
        ("truck", r.truck),
        ("obstacle", r.obstacle),
        ("pick", r.pick),
        ("drop", r.drop),
        ("collection", r.collection),
    ];
    if let Some((name, _)) = rewards.iter().find(|(_, v)| !v.is_finite()) {
        return Err(bad(format!("rewards.{name}"), "must be a finite number"));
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
            return Err(bad(
                format!("faults.scheduled[{i}].lifter"),
                format!("{} but there are {n} lifters", f.lifter),
            ));
        }
    }
    Ok(())
}

/// Boxes and truck bodies lie on the floor; they are returned by name.
fn check_solids(cfg: &ScenarioConfig) -> Result<Solids, ScenarioError> {
    let mut solid = vec![];
    for (i, b) in cfg.boxes.iter().enumerate() {
        check_box(cfg, &format!("boxes[{i}]"), b.min, b.max)?;
        solid.push((format!("boxes[{i}]"), rect(b.min, b.max)));
    }
    for (i, t) in cfg.trucks.iter().enumerate() {
        check_box(cfg, &format!("trucks[{i}]"), t.min, t.max)?;
        within(&format!("trucks[{i}].zone_depth"), t.zone_depth, 1, 2000)?;
        solid.push((format!("trucks[{i}]"), rect(t.min, t.max)));
    }
    Ok(solid)
}

/// At least one truck, and every drop zone on the floor and clear of other solids.
fn check_trucks(cfg: &ScenarioConfig, solid: &Solids) -> Result<(), ScenarioError> {
    if cfg.trucks.is_empty() {
        return Err(bad("trucks", "a factory needs at least one truck"));
    }
    let (fw, fh) = (cfg.floor.width, cfg.floor.height);
    for (i, z) in cfg.trucks.iter().map(truck).enumerate() {
        let zone = StaticBox { x0: z.zone_x0, y0: z.zone_y0, x1: z.zone_x1, y1: z.zone_y1, kind: 0 };
        if z.zone_x0 < 0 || z.zone_y0 < 0 || z.zone_x1 > fw || z.zone_y1 > fh {
            return Err(bad(format!("trucks[{i}].loading_edge"), "the drop zone in front of it leaves the floor"));
        }
        let own = format!("trucks[{i}]");
        if let Some((name, _)) = solid.iter().find(|(name, b)| *name != own && boxes_overlap(b, &zone)) {
            return Err(bad(format!("trucks[{i}].loading_edge"), format!("the drop zone overlaps {name}")));
        }
    }
    Ok(())
}

/// How far a lifter can start from its spawn point: its radius plus the jitter, which
/// moves it at most j√2 < 1.5 j.
fn spawn_reach(cfg: &ScenarioConfig) -> i32 {
    cfg.lifter.radius + (3 * cfg.lifter.spawn_jitter + 1) / 2
}

fn inside(cfg: &ScenarioConfig, p: [i32; 2], margin: i32) -> bool {
    p[0] >= margin && p[1] >= margin && p[0] <= cfg.floor.width - margin && p[1] <= cfg.floor.height - margin
}

fn close(a: [i32; 2], b: [i32; 2], d: i32) -> bool {
    let (dx, dy) = ((a[0] - b[0]) as i64, (a[1] - b[1]) as i64);
    dx * dx + dy * dy < (d as i64).pow(2)
}

/// Jittered lifters start clear of the walls, the solids and each other.
fn check_spawns(cfg: &ScenarioConfig, solid: &Solids) -> Result<(), ScenarioError> {
    let spawn_r = spawn_reach(cfg);
    for (i, s) in cfg.spawns.iter().enumerate() {
        let field = format!("spawns[{i}]");
        if !inside(cfg, *s, spawn_r) {
            return Err(bad(field, format!("{s:?} is closer than {spawn_r} cm (radius + jitter) to a wall")));
        }
        if let Some((name, _)) = solid.iter().find(|(_, b)| circle_overlaps_box(s[0], s[1], spawn_r, b)) {
            return Err(bad(field, format!("{s:?} overlaps {name} within radius + jitter")));
        }
        if let Some(k) = cfg.spawns[..i].iter().position(|t| close(*s, *t, 2 * spawn_r)) {
            return Err(bad(field, format!("is closer than {} cm to spawns[{k}]", 2 * spawn_r)));
        }
    }
    Ok(())
}

/// Enough stock slots for a collection, each on the floor and reachable by a lifter.
fn check_stock(cfg: &ScenarioConfig, solid: &Solids) -> Result<(), ScenarioError> {
    let bricks = cfg.collection_per_lifter as usize * cfg.spawns.len();
    if cfg.stock.len() < bricks {
        return Err(bad(
            "stock",
            format!("{} slots for {bricks} bricks (collection_per_lifter × lifters)", cfg.stock.len()),
        ));
    }
    let r = cfg.lifter.radius;
    for (i, p) in cfg.stock.iter().enumerate() {
        let field = format!("stock[{i}]");
        if !inside(cfg, *p, 0) {
            return Err(bad(field, format!("{p:?} is off the floor")));
        }
        if let Some((name, _)) = solid.iter().find(|(_, b)| circle_overlaps_box(p[0], p[1], r, b)) {
            return Err(bad(field, format!("{p:?} is within a lifter's radius of {name}, so no lifter can reach it")));
        }
    }
    Ok(())
}

/// The box a machine's lane sweeps.
fn lane(m: &MachineConfig) -> StaticBox {
    StaticBox {
        x0: m.from[0].min(m.to[0]),
        y0: m.from[1].min(m.to[1]),
        x1: m.from[0].max(m.to[0]) + m.size[0],
        y1: m.from[1].max(m.to[1]) + m.size[1],
        kind: 0,
    }
}

/// Machines shuttle along axis-aligned lanes on the floor, clear of solids and spawns.
fn check_machines(cfg: &ScenarioConfig, solid: &Solids) -> Result<(), ScenarioError> {
    let spawn_r = spawn_reach(cfg);
    for (i, m) in cfg.machines.iter().enumerate() {
        let field = format!("machines[{i}]");
        if m.size[0] <= 0 || m.size[1] <= 0 {
            return Err(bad(format!("{field}.size"), "both sides must be positive"));
        }
        if m.from[0] != m.to[0] && m.from[1] != m.to[1] {
            return Err(bad(format!("{field}.to"), "the lane must be axis-aligned (same x or same y as `from`)"));
        }
        within(&format!("{field}.speed"), m.speed, 1, 200)?;
        let lane = lane(m);
        if lane.x0 < 0 || lane.y0 < 0 || lane.x1 > cfg.floor.width || lane.y1 > cfg.floor.height {
            return Err(bad(field, "its lane leaves the floor"));
        }
        if let Some((name, _)) = solid.iter().find(|(_, b)| boxes_overlap(b, &lane)) {
            return Err(bad(field, format!("its lane crosses {name}")));
        }
        if let Some(k) = cfg.spawns.iter().position(|s| circle_overlaps_box(s[0], s[1], spawn_r, &lane)) {
            return Err(bad(field, format!("its lane crosses spawns[{k}] (radius + jitter)")));
        }
    }
    Ok(())
}

/// Human loops stay on the floor, away from spawns, and walk through no solid and across
/// no machine's lane.
fn check_humans(cfg: &ScenarioConfig, solid: &Solids) -> Result<(), ScenarioError> {
    let hr = cfg.human.radius;
    let spawn_r = spawn_reach(cfg);
    let lanes: Vec<StaticBox> = cfg.machines.iter().map(lane).collect();
    for (i, h) in cfg.humans.iter().enumerate() {
        let field = format!("humans[{i}].route");
        if h.route.len() < 2 {
            return Err(bad(field, "needs at least two waypoints"));
        }
        for (w, p) in h.route.iter().enumerate() {
            let at = format!("{field}[{w}]");
            if !inside(cfg, *p, hr) {
                return Err(bad(at, format!("{p:?} is closer than the human radius to a wall")));
            }
            if let Some(k) = cfg.spawns.iter().position(|s| close(*s, *p, spawn_r + hr)) {
                return Err(bad(at, format!("{p:?} is within reach of spawns[{k}]")));
            }
            let q = h.route[(w + 1) % h.route.len()];
            if let Some((name, _)) = solid.iter().find(|(_, b)| segment_circle_overlaps_box(*p, q, hr, b)) {
                return Err(bad(at, format!("the walk from {p:?} to {q:?} enters {name}")));
            }
            // A human and a machine that meet head-on would each wait for the other forever.
            if let Some(m) = lanes.iter().position(|b| segment_circle_overlaps_box(*p, q, hr, b)) {
                return Err(bad(at, format!("the walk from {p:?} to {q:?} crosses the lane of machines[{m}]")));
            }
        }
    }
    Ok(())
}

fn rect(min: [i32; 2], max: [i32; 2]) -> StaticBox {
    StaticBox { x0: min[0], y0: min[1], x1: max[0], y1: max[1], kind: 0 }
}

fn check_box(cfg: &ScenarioConfig, field: &str, min: [i32; 2], max: [i32; 2]) -> Result<(), ScenarioError> {
    let (fw, fh) = (cfg.floor.width, cfg.floor.height);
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

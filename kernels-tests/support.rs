//! What the GPU tests share: the device (or "skipped"), scenarios with faults, seeded
//! random states, sentinels, and a comparison of two worlds that names the step, the
//! factory, the entity and the field of every mismatch.

use lifters::gpu::GpuContext;
use lifters::sim::consts::*;
use lifters::sim::layout::*;
use lifters::sim::rng::Sequence;
use lifters::sim::rules::{Access, Data, Rule};
use lifters::sim::scenario::{Scenario, ScenarioConfig, ScheduledFaultConfig};
use lifters::sim::state::{Dims, Field, Per, World};
use std::ops::Range;
use std::sync::{Arc, OnceLock};

/// The shared device, or `None` (the caller prints "skipped" and passes) when there is
/// no adapter — a failure instead when `LIFTERS_REQUIRE_GPU=1`.
pub fn gpu(test: &str) -> Option<Arc<GpuContext>> {
    static CTX: OnceLock<Result<Arc<GpuContext>, String>> = OnceLock::new();
    let ctx = CTX.get_or_init(|| {
        let r = GpuContext::new().map_err(|e| format!("{e:#}"));
        if let Ok(c) = &r {
            eprintln!("kernel tests on {}", c.describe());
        }
        r
    });
    or_skip(test, ctx.clone())
}

/// `r`'s value, or `None` after printing "skipped" when there is no adapter (`r`'s error)
/// — a failure instead when `LIFTERS_REQUIRE_GPU=1`.
pub fn or_skip<T>(test: &str, r: Result<T, String>) -> Option<T> {
    match r {
        Ok(x) => Some(x),
        Err(e) => {
            if std::env::var("LIFTERS_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("{test}: LIFTERS_REQUIRE_GPU=1 but there is no usable GPU adapter: {e}");
            }
            println!("{test}: skipped (no GPU adapter: {e})");
            None
        }
    }
}

/// A built-in scenario with every kind of fault on: random failures with repairs,
/// scheduled failures (with and without repair), and short episodes so that rollouts
/// pass through auto-resets.
/// `tweak` is applied to the configuration before it is compiled.
pub fn faulty_with(name: &str, seed: u32, max_steps: u32, tweak: impl Fn(&mut ScenarioConfig)) -> Scenario {
    let mut cfg = ScenarioConfig::builtin(name, seed).expect("valid name").expect("a built-in");
    let n = cfg.spawns.len() as u32;
    cfg.max_steps = max_steps;
    cfg.faults.rate = 0.002;
    cfg.faults.repair_steps = 40;
    cfg.faults.scheduled = vec![
        ScheduledFaultConfig { lifter: 0, step: 50, repair_after: 30 },
        ScheduledFaultConfig { lifter: 1 % n, step: 120, repair_after: 0 },
        ScheduledFaultConfig { lifter: 2 % n, step: 120, repair_after: 15 },
        ScheduledFaultConfig { lifter: (n - 1) % n, step: 200, repair_after: 60 },
    ];
    tweak(&mut cfg);
    Scenario::compile(cfg, seed).expect("a valid scenario")
}

/// A word that no kernel writes: NaN as f32, absurd as an integer.
pub const SENTINEL: u32 = 0x7fc0_dead;

/// The part of a lifter's observation that `rule` writes.
pub fn obs_part(s: &Scenario, rule: &str) -> Range<usize> {
    let rays = lifters::sim::rules::cast_rays::rays_offset(&s.params);
    match rule {
        "observe" => 0..rays,
        "cast_rays" => rays..s.obs_len(),
        _ => 0..s.obs_len(),
    }
}

/// Fills every field that `rule` fully overwrites with the sentinel, so that an entry its
/// kernel fails to write shows up as a mismatch.
pub fn fill_outputs(s: &Scenario, w: &mut World, rule: &Rule) {
    fill_outputs_not_read_by(s, w, rule, &[]);
}

/// [`fill_outputs`], but not of the fields that one of `before` reads: the rules before
/// `rule` in a fused pass, which must find their real values when the pass starts.
pub fn fill_outputs_not_read_by(s: &Scenario, w: &mut World, rule: &Rule, before: &[&Rule]) {
    let d = w.dims.obs;
    let read_before = |f: Field| {
        before.iter().flat_map(|r| r.spec.bindings).any(|b| b.data == Data::State(f) && b.access != Access::Write)
    };
    for b in rule.spec.bindings {
        let (Data::State(f), Access::Write) = (b.data, b.access) else { continue };
        if read_before(f) {
            continue;
        }
        let words: &mut [u32] = bytemuck::cast_slice_mut(w.bytes_mut(f));
        if f == Field::Obs {
            let part = obs_part(s, rule.name);
            for lifter in words.chunks_exact_mut(d) {
                lifter[part.clone()].fill(SENTINEL);
            }
        } else {
            words.fill(SENTINEL);
        }
    }
}

/// Names an observation element.
fn obs_element(s: &Scenario, e: usize) -> String {
    let k = s.params.neighbour_slots as usize;
    let rays = lifters::sim::rules::cast_rays::rays_offset(&s.params);
    let names = [
        "x",
        "y",
        "vx",
        "vy",
        "carrying",
        "active",
        "goal ux",
        "goal uy",
        "goal distance",
        "no goal",
        "cell dx",
        "cell dy",
        "cell area",
    ];
    if e < names.len() {
        format!("obs[{e}] ({})", names[e])
    } else if e < rays {
        let j = e - OBS_NEIGHBOURS as usize;
        let what = ["dx", "dy", "carrying", "present"][j % 4];
        format!("obs[{e}] (neighbour slot {} {what} of {k})", j / 4)
    } else {
        let j = e - rays;
        let r = RAY_STRIDE as usize;
        let what = match j % r {
            t if t < RAY_TAGS as usize => format!("tag {t}"),
            t if t == RAY_TAGS as usize => "miss".into(),
            _ => "fraction".into(),
        };
        format!("obs[{e}] (ray {} {what})", j / r)
    }
}

/// The entity an element of field `f` belongs to, within one factory; `None` for the
/// padding of an empty kind.
fn entity(s: &Scenario, d: &Dims, f: Field, item: usize) -> Option<String> {
    let per = f.per();
    if item >= per.used(d) {
        return None;
    }
    Some(match per {
        Per::Lifter => format!("lifter {item}"),
        Per::NeighbourSlot => format!("lifter {} slot {}", item / d.slots, item % d.slots),
        Per::Human => format!("human {item}"),
        Per::Machine => format!("machine {item}"),
        Per::Brick => format!("brick {item}"),
        Per::BrickGroup => format!("brick group {item}"),
        Per::Factory => "the factory".into(),
        Per::ObsFloat => format!("lifter {} {}", item / d.obs, obs_element(s, item % d.obs)),
        Per::ActionWord => format!("lifter {} action word {}", item / d.action_words, item % d.action_words),
    })
}

/// Whether two f32 words agree: observations and rewards within 1e-5; cell centroids and
/// areas (cm, cm²) within 1e-5 of their magnitude, the same relative accuracy.
fn close(f: Field, cpu: f32, gpu: f32) -> bool {
    if cpu.to_bits() == gpu.to_bits() {
        return true;
    }
    let tol = if f == Field::Cells { 1e-5 * cpu.abs().max(1.0) } else { 1e-5 };
    (cpu - gpu).abs() <= tol
}

/// Compares `fields` of two worlds; the error lists the first mismatches, each with the
/// factory, the entity and the field, under `label` (which names the step).
pub fn compare(s: &Scenario, cpu: &World, gpu: &World, fields: &[Field], label: &str) -> Result<(), String> {
    let d = cpu.dims;
    let mut lines = vec![];
    let mut count = 0usize;
    for &f in fields {
        let a: &[u32] = bytemuck::cast_slice(cpu.bytes(f));
        let g: &[u32] = bytemuck::cast_slice(gpu.bytes(f));
        let words = f.words();
        let per_elem = words.len();
        let per_factory = f.per().stride(&d) * per_elem;
        for (idx, (&x, &y)) in a.iter().zip(g).enumerate() {
            let (name, scalar, _) = words[idx % per_elem];
            let float = scalar == Scalar::F32;
            let same = if float { close(f, f32::from_bits(x), f32::from_bits(y)) } else { x == y };
            if same {
                continue;
            }
            let factory = idx / per_factory;
            let Some(who) = entity(s, &d, f, (idx % per_factory) / per_elem) else { continue };
            count += 1;
            if lines.len() < 8 {
                let field = if name.is_empty() { f.name().to_string() } else { format!("{}.{name}", f.name()) };
                let show = |v: u32| {
                    if v == SENTINEL {
                        "never written".to_string()
                    } else if float {
                        format!("{:e}", f32::from_bits(v))
                    } else {
                        format!("{}", v as i32)
                    }
                };
                lines.push(format!(
                    "{label}: factory {factory}, {who}, field {field}: cpu {} gpu {}",
                    show(x),
                    show(y)
                ));
            }
        }
    }
    if count == 0 { Ok(()) } else { Err(format!("{count} mismatches; first ones:\n{}", lines.join("\n"))) }
}

/// Pushes a state reached by random play into corners that random play seldom visits:
/// lifters crowding one brick, loaded lifters in drop zones, collections and episodes
/// about to end, failures and repairs, scheduled-fault steps, humans arriving at
/// waypoints or brushing lifters, machines at the ends of their lanes. Keeps the state's
/// invariants (a brick's holder and its lifter's cargo agree, as `World::check_consistent`
/// asks; failed lifters carry nothing; `collection_delivered` counts the delivered bricks).
/// Factory f gets situation `(first + f) % 9`, so a few factories cover them all. One
/// `match` over the situations, so the catalogue reads in one place (~170 lines).
#[allow(clippy::too_many_lines)] // the catalogue of situations, one match arm each
pub fn perturb(s: &Scenario, w: &mut World, seed: u32, first: u32) {
    let mut rng = Sequence::new(seed, STREAM_TEST);
    let p = s.params;
    let r = p.lifter_radius;
    let inside = |v: i32, size: i32| v.clamp(r, size - r);
    for f in 0..w.dims.factories {
        let choice = (first + f as u32) % 9;
        let picks: Vec<u32> = (0..16).map(|_| rng.next_u32()).collect();
        w.with_factory(f, |mut w| {
            let n = w.pos.len();
            let bricks = w.bricks.len();
            let zone_point = |t: &Truck, u: u32, v: u32| Vec2i {
                x: t.zone_x0 + (u % (t.zone_x1 - t.zone_x0 + 1) as u32) as i32,
                y: t.zone_y0 + (v % (t.zone_y1 - t.zone_y0 + 1) as u32) as i32,
            };
            let give_brick = |w: &mut lifters::sim::state::FactoryMut, i: usize| {
                if w.cargo[i] != NONE || w.health[i].active == 0 {
                    return;
                }
                if let Some(b) = w.bricks.iter().position(|b| b.holder == BRICK_ON_FLOOR) {
                    w.bricks[b].holder = i as i32;
                    w.cargo[i] = b as i32;
                }
            };
            // The end of a collection, as the rules reach it: every brick delivered but the
            // carried ones and the first `floor` left on the floor, `collection_delivered`
            // counting them (a collection completes only with every brick delivered, and
            // its successor is laid out around no carried brick).
            let near_collection_end = |w: &mut lifters::sim::state::FactoryMut, floor: usize| {
                // A brick is left on the floor where none is carried: with every brick
                // delivered the collection would already have been replaced.
                let mut left = floor.max(w.cargo.iter().all(|&c| c == NONE) as usize);
                for b in w.bricks.iter_mut().filter(|b| b.holder == BRICK_ON_FLOOR) {
                    if left > 0 {
                        left -= 1;
                    } else {
                        b.holder = BRICK_DELIVERED;
                    }
                }
                w.clock.collection_delivered = w.bricks.iter().filter(|b| b.holder == BRICK_DELIVERED).count() as u32;
            };
            match choice {
                0 => {
                    // Several lifters within reach of one floor brick (pick contention).
                    if let Some(b) = (0..bricks)
                        .map(|k| (k + picks[0] as usize) % bricks)
                        .find(|&k| w.bricks[k].holder == BRICK_ON_FLOOR)
                    {
                        let at = w.bricks[b];
                        for (k, i) in [0, n / 2, n - 1].into_iter().enumerate() {
                            let dx = (picks[1 + k] % 200) as i32 - 100;
                            let dy = (picks[4 + k] % 200) as i32 - 100;
                            w.pos[i] = Vec2i { x: inside(at.x + dx, p.floor_w), y: inside(at.y + dy, p.floor_h) };
                        }
                    }
                }
                1 | 2 => {
                    // Loaded lifters in drop zones, the collection possibly completing.
                    give_brick(&mut w, 0);
                    give_brick(&mut w, n - 1);
                    for i in 0..n {
                        if w.cargo[i] != NONE && picks[i % 16].is_multiple_of(2) {
                            let t = &s.trucks[picks[(i + 3) % 16] as usize % s.trucks.len()];
                            w.pos[i] = zone_point(t, picks[(i + 5) % 16], picks[(i + 7) % 16]);
                        }
                    }
                    if choice == 2 {
                        near_collection_end(&mut w, picks[9] as usize % 2);
                    }
                }
                3 => w.clock.step = p.max_steps - 1,
                4 => {
                    // Failures now, repairs due now, and the episode ending as well.
                    for i in 0..n {
                        let roll = picks[i % 16] % 4;
                        if roll == 0 && w.health[i].active != 0 {
                            w.health[i] = Health {
                                active: 0,
                                repair_at: if picks[15].is_multiple_of(2) { 0 } else { w.clock.step + 5 },
                            };
                            let c = w.cargo[i];
                            if c != NONE {
                                let at = w.pos[i];
                                w.lay_brick(c as usize, at);
                                w.cargo[i] = NONE;
                            }
                        } else if roll == 1 && w.health[i].active == 0 {
                            w.health[i].repair_at = w.clock.step;
                        }
                    }
                    if picks[14].is_multiple_of(3) {
                        w.clock.step = p.max_steps - 1;
                        give_brick(&mut w, 0);
                        near_collection_end(&mut w, 0);
                        if w.cargo[0] != NONE {
                            w.pos[0] = zone_point(&s.trucks[0], picks[2], picks[3]);
                        }
                    }
                }
                5 if !s.faults.is_empty() => {
                    w.clock.step = s.faults[picks[0] as usize % s.faults.len()].step;
                }
                6 => {
                    // Humans about to reach their waypoint, or next to a lifter — some of
                    // them about to give way after waiting.
                    for (h, route) in s.routes.iter().enumerate() {
                        let goal = s.waypoints[(route.first + w.walk[h].target) as usize];
                        w.walk[h].pause = 0;
                        w.walk[h].waited = if picks[(h + 2) % 16].is_multiple_of(2) { p.yield_patience - 1 } else { 0 };
                        if picks[h % 16].is_multiple_of(2) {
                            w.human_pos[h] = Vec2i { x: goal.x + (picks[(h + 1) % 16] % 7) as i32 - 3, y: goal.y };
                        } else {
                            let l = w.pos[h % n];
                            w.human_pos[h] =
                                Vec2i { x: inside(l.x + p.lifter_radius + p.human_radius + 5, p.floor_w), y: l.y };
                        }
                    }
                }
                7 => {
                    // Machines at the ends of their lanes, some about to give way; and
                    // lifters in front of some of them, so that they wait.
                    for (m, path) in s.machines.iter().enumerate() {
                        let waited = if picks[(m + 5) % 16].is_multiple_of(2) { p.yield_patience - 1 } else { 0 };
                        w.shuttle[m] = if picks[m % 16].is_multiple_of(2) {
                            Shuttle { offset: (path.length - path.speed / 2).max(0), dir: 1, waited }
                        } else {
                            Shuttle { offset: (path.speed / 2).min(path.length), dir: -1, waited }
                        };
                        let (x0, y0, x1, _) = lifters::sim::geometry::machine_box(path, w.shuttle[m].offset);
                        let i = m % n;
                        if w.health[i].active != 0 && picks[(m + 9) % 16].is_multiple_of(2) {
                            let x =
                                if w.shuttle[m].dir > 0 { x1 + p.lifter_radius + 5 } else { x0 - p.lifter_radius - 5 };
                            w.pos[i] = Vec2i { x: inside(x, p.floor_w), y: inside(y0 + 20, p.floor_h) };
                        }
                    }
                }
                8 if !s.machines.is_empty() => {
                    // Humans a few centimetres from a machine's box, on the side away from
                    // their waypoint, so that their next step walks into it and they wait
                    // (the builtin layouts keep walkways and lanes apart); some about to give way.
                    for (h, route) in s.routes.iter().enumerate() {
                        let m = h % s.machines.len();
                        let (x0, y0, x1, y1) = lifters::sim::geometry::machine_box(&s.machines[m], w.shuttle[m].offset);
                        let goal = s.waypoints[(route.first + w.walk[h].target) as usize];
                        let (cx, cy) = ((x0 + x1) / 2, (y0 + y1) / 2);
                        // Away from the waypoint (east where it is the box's centre).
                        let (dx, dy) = if (cx, cy) == (goal.x, goal.y) {
                            (1.0, 0.0)
                        } else {
                            ((cx - goal.x) as f64, (cy - goal.y) as f64)
                        };
                        let len = dx.hypot(dy);
                        // Out from the box's centre to the first point clear of it, within
                        // the box's size and the human's.
                        let clear = (0..1 + (x1 - x0 + y1 - y0 + 2 * p.human_radius) / 4)
                            .map(|k| {
                                let t = 4.0 * k as f64;
                                Vec2i { x: cx + (dx / len * t) as i32, y: cy + (dy / len * t) as i32 }
                            })
                            .find(|q| {
                                !lifters::sim::geometry::circle_overlaps_rect(q.x, q.y, p.human_radius, x0, y0, x1, y1)
                            })
                            .expect("a point clear of the box");
                        w.human_pos[h] = clear;
                        w.walk[h].pause = 0;
                        w.walk[h].waited = if picks[h % 16].is_multiple_of(2) { p.yield_patience - 1 } else { 0 };
                    }
                }
                _ => {}
            }
        });
    }
}

/// Seeded actions for one step as action words: the counter-RNG random discrete actions,
/// or continuous ones that include exact rounding ties and values beyond [-1, 1].
pub fn action_words(s: &Scenario, factories: usize, step: u32) -> Vec<u32> {
    let n = factories * s.lifters();
    if s.params.continuous == 0 {
        let mut a = vec![0u32; n];
        lifters::sim::vecenv::random_actions(s, factories, step, &mut a);
        return a;
    }
    let mut rng = Sequence::new(step.wrapping_mul(7919) ^ s.params.seed, STREAM_TEST);
    let speed = s.params.lifter_speed;
    (0..2 * n)
        .map(|_| {
            let v = if rng.next_u32().is_multiple_of(2) {
                // k / (2 · speed): a whole number of half-centimetres, ties included.
                rng.range_i32(-2 * speed - 3, 2 * speed + 3) as f32 / (2 * speed) as f32
            } else {
                (rng.unit_f64() * 2.6 - 1.3) as f32
            };
            v.to_bits()
        })
        .collect()
}

/// Steps `env` with action words as `action_words` makes them.
pub fn step_words(env: &mut dyn lifters::sim::vecenv::VecEnv, words: &[u32]) -> anyhow::Result<()> {
    use lifters::sim::vecenv::Actions;
    if env.scenario().params.continuous == 0 {
        env.step(Actions::Discrete(words))
    } else {
        let v: Vec<f32> = words.iter().map(|&w| f32::from_bits(w)).collect();
        env.step(Actions::Continuous(&v))
    }
}

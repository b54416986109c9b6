//! What the GPU tests share: the device (or "skipped"), scenarios with faults, seeded
//! random states, sentinels, and a comparison of two worlds that names the step, the
//! factory, the entity and the field of every mismatch.

use lifters::consts::*;
use lifters::gpu::kernels::{Access, Buf, kernel, world_bytes, world_bytes_mut};
use lifters::gpu::GpuContext;
use lifters::layout::*;
use lifters::rng::Sequence;
use lifters::scenario::{Scenario, ScenarioConfig, ScheduledFaultConfig};
use lifters::world::{Dims, World};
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
    match ctx {
        Ok(c) => Some(c.clone()),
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

/// The part of a lifter's observation that `kernel` writes.
pub fn obs_part(s: &Scenario, kernel: &str) -> Range<usize> {
    let rays = lifters::rays::rays_offset(&s.params);
    match kernel {
        "observe" => 0..rays,
        "cast_rays" => rays..s.obs_len(),
        _ => 0..s.obs_len(),
    }
}

/// Fills every buffer that `kernels` fully overwrite with the sentinel, so that an entry
/// a kernel fails to write shows up as a mismatch.
pub fn fill_outputs(s: &Scenario, w: &mut World, kernels: &[&str]) {
    let d = w.dims.obs;
    for name in kernels {
        let k = kernel(name).expect("a kernel");
        for &(b, access) in k.bindings {
            if access != Access::Write {
                continue;
            }
            let Some(bytes) = world_bytes_mut(w, b) else { continue };
            let words: &mut [u32] = bytemuck::cast_slice_mut(bytes);
            if b == Buf::Obs {
                let part = obs_part(s, name);
                for lifter in words.chunks_exact_mut(d) {
                    lifter[part.clone()].fill(SENTINEL);
                }
            } else {
                words.fill(SENTINEL);
            }
        }
    }
}

/// (field name, is f32) of each 4-byte word of one element of `b`.
fn words_of(b: Buf) -> Vec<(&'static str, bool)> {
    fn of<T: GpuStruct>() -> Vec<(&'static str, bool)> {
        T::fields().into_iter().map(|(n, t, _)| (n, t == "f32")).collect()
    }
    match b {
        Buf::Pos | Buf::Vel | Buf::Proposal | Buf::HumanPos => of::<Vec2i>(),
        Buf::Health => of::<Health>(),
        Buf::Events => of::<StepEvents>(),
        Buf::Totals => of::<EventTotals>(),
        Buf::Cells => of::<CellStats>(),
        Buf::Walk => of::<Walk>(),
        Buf::Shuttle => of::<Shuttle>(),
        Buf::Bricks => of::<Brick>(),
        Buf::Clock => of::<Clock>(),
        Buf::Stats => of::<FactoryStats>(),
        Buf::Reward | Buf::Obs => vec![("", true)],
        _ => vec![("", false)],
    }
}

/// Names an observation element.
fn obs_element(s: &Scenario, e: usize) -> String {
    let k = s.params.neighbour_slots as usize;
    let rays = lifters::rays::rays_offset(&s.params);
    let names = ["x", "y", "vx", "vy", "carrying", "active", "goal ux", "goal uy", "goal distance", "no goal", "cell dx", "cell dy", "cell area"];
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

/// The entity an element of buffer `b` belongs to, within one factory; `None` for the
/// padding of an empty kind.
fn entity(s: &Scenario, d: &Dims, b: Buf, item: usize) -> Option<String> {
    let used = match b {
        Buf::Neighbours => d.lifters * d.slots,
        Buf::HumanPos | Buf::Walk => d.humans,
        Buf::Shuttle => d.machines,
        _ => b.per_factory(d),
    };
    if item >= used {
        return None;
    }
    Some(match b {
        Buf::Neighbours => format!("lifter {} slot {}", item / d.slots, item % d.slots),
        Buf::HumanPos | Buf::Walk => format!("human {item}"),
        Buf::Shuttle => format!("machine {item}"),
        Buf::Bricks | Buf::Owner => format!("brick {item}"),
        Buf::Clock | Buf::Stats => "the factory".into(),
        Buf::Obs => format!("lifter {} {}", item / d.obs, obs_element(s, item % d.obs)),
        Buf::Actions => format!("lifter {} action word {}", item / d.action_words, item % d.action_words),
        _ => format!("lifter {item}"),
    })
}

/// Whether two f32 words agree: observations and rewards within 1e-5; cell centroids and
/// areas (cm, cm²) within 1e-5 of their magnitude, the same relative accuracy.
fn close(b: Buf, cpu: f32, gpu: f32) -> bool {
    if cpu.to_bits() == gpu.to_bits() {
        return true;
    }
    let tol = if b == Buf::Cells { 1e-5 * cpu.abs().max(1.0) } else { 1e-5 };
    (cpu - gpu).abs() <= tol
}

/// Compares `fields` of two worlds; the error lists the first mismatches, each with the
/// factory, the entity and the field, under `label` (which names the step).
pub fn compare(s: &Scenario, cpu: &World, gpu: &World, fields: &[Buf], label: &str) -> Result<(), String> {
    let d = cpu.dims;
    let mut lines = vec![];
    let mut count = 0usize;
    for &b in fields {
        let (Some(a), Some(g)) = (world_bytes(cpu, b), world_bytes(gpu, b)) else { continue };
        let a: &[u32] = bytemuck::cast_slice(a);
        let g: &[u32] = bytemuck::cast_slice(g);
        let words = words_of(b);
        let per_elem = words.len();
        let per_factory = b.per_factory(&d) * per_elem;
        for (idx, (&x, &y)) in a.iter().zip(g).enumerate() {
            let (name, float) = words[idx % per_elem];
            let same = if float { close(b, f32::from_bits(x), f32::from_bits(y)) } else { x == y };
            if same {
                continue;
            }
            let f = idx / per_factory;
            let Some(who) = entity(s, &d, b, (idx % per_factory) / per_elem) else { continue };
            count += 1;
            if lines.len() < 8 {
                let field = if name.is_empty() { b.name().to_string() } else { format!("{}.{name}", b.name()) };
                let show = |v: u32| {
                    if v == SENTINEL {
                        "never written".to_string()
                    } else if float {
                        format!("{:e}", f32::from_bits(v))
                    } else {
                        format!("{}", v as i32)
                    }
                };
                lines.push(format!("{label}: factory {f}, {who}, field {field}: cpu {} gpu {}", show(x), show(y)));
            }
        }
    }
    if count == 0 { Ok(()) } else { Err(format!("{count} mismatches; first ones:\n{}", lines.join("\n"))) }
}

/// Pushes a state reached by random play into corners that random play seldom visits:
/// lifters crowding one brick, loaded lifters in drop zones, collections and episodes
/// about to end, failures and repairs, scheduled-fault steps, humans arriving at
/// waypoints or brushing lifters, machines at the ends of their lanes. Keeps the state's
/// invariants (a brick's holder and its lifter's cargo agree; failed lifters carry nothing).
/// Factory f gets situation `(first + f) % 9`, so a few factories cover them all.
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
            let give_brick = |w: &mut lifters::world::FactoryMut, i: usize| {
                if w.cargo[i] != NONE || w.health[i].active == 0 {
                    return;
                }
                if let Some(b) = w.bricks.iter().position(|b| b.holder == BRICK_ON_FLOOR) {
                    w.bricks[b].holder = i as i32;
                    w.cargo[i] = b as i32;
                }
            };
            match choice {
                0 => {
                    // Several lifters within reach of one floor brick (pick contention).
                    if let Some(b) = (0..bricks).map(|k| (k + picks[0] as usize) % bricks).find(|&k| w.bricks[k].holder == BRICK_ON_FLOOR) {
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
                        w.clock.collection_delivered = p.bricks.saturating_sub(1 + picks[9] % 2);
                    }
                }
                3 => w.clock.step = p.max_steps - 1,
                4 => {
                    // Failures now, repairs due now, and the episode ending as well.
                    for i in 0..n {
                        let roll = picks[i % 16] % 4;
                        if roll == 0 && w.health[i].active != 0 {
                            w.health[i] = Health { active: 0, repair_at: if picks[15].is_multiple_of(2) { 0 } else { w.clock.step + 5 } };
                            let c = w.cargo[i];
                            if c != NONE {
                                w.bricks[c as usize] = Brick { x: w.pos[i].x, y: w.pos[i].y, holder: BRICK_ON_FLOOR };
                                w.cargo[i] = NONE;
                            }
                        } else if roll == 1 && w.health[i].active == 0 {
                            w.health[i].repair_at = w.clock.step;
                        }
                    }
                    if picks[14].is_multiple_of(3) {
                        w.clock.step = p.max_steps - 1;
                        w.clock.collection_delivered = p.bricks - 1;
                        give_brick(&mut w, 0);
                        if w.cargo[0] != NONE {
                            w.pos[0] = zone_point(&s.trucks[0], picks[2], picks[3]);
                        }
                    }
                }
                5
                    if !s.faults.is_empty() => {
                        w.clock.step = s.faults[picks[0] as usize % s.faults.len()].step;
                    }
                6 => {
                    // Humans about to reach their waypoint, or next to a lifter.
                    for (h, route) in s.routes.iter().enumerate() {
                        let goal = s.waypoints[(route.first + w.walk[h].target) as usize];
                        w.walk[h].pause = 0;
                        if picks[h % 16].is_multiple_of(2) {
                            w.human_pos[h] = Vec2i { x: goal.x + (picks[(h + 1) % 16] % 7) as i32 - 3, y: goal.y };
                        } else {
                            let l = w.pos[h % n];
                            w.human_pos[h] = Vec2i { x: inside(l.x + p.lifter_radius + p.human_radius + 5, p.floor_w), y: l.y };
                        }
                    }
                }
                7 => {
                    // Machines at the ends of their lanes.
                    for (m, path) in s.machines.iter().enumerate() {
                        w.shuttle[m] = if picks[m % 16].is_multiple_of(2) {
                            Shuttle { offset: (path.length - path.speed / 2).max(0), dir: 1 }
                        } else {
                            Shuttle { offset: (path.speed / 2).min(path.length), dir: -1 }
                        };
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
        lifters::vecenv::random_actions(s, factories, step, &mut a);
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
pub fn step_words(env: &mut dyn lifters::vecenv::VecEnv, words: &[u32]) -> anyhow::Result<()> {
    use lifters::vecenv::Actions;
    if env.scenario().params.continuous == 0 {
        env.step(Actions::Discrete(words))
    } else {
        let v: Vec<f32> = words.iter().map(|&w| f32::from_bits(w)).collect();
        env.step(Actions::Continuous(&v))
    }
}

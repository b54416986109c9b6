//! The WGSL kernels: which buffers each one binds, how many threads it runs per factory,
//! and how its shader is composed from the generated prelude, the shared helpers and its
//! own file in `shaders/` (named like its CPU twin in [`crate::systems`]).
//!
//! One name connects a rule, its shader, its CPU twin and its test. Kernel `<name>` lives
//! in `shaders/<name>.wgsl`, which holds only the rule, for one thread:
//!
//! - `fn <name>_at(f: u32, i: u32, id: u32)` for a kernel with a thread per entity: `f` is
//!   the factory within the chunk, `i` the entity within the factory (lifter, human,
//!   machine, brick or slot, as [`Threads`] says; the shader may name it `h`, `m`, `j`…),
//!   and `id = f * n + i` the thread's index in the chunk, which also indexes the
//!   per-entity buffers;
//! - `fn <name>_at(f: u32)` for a kernel with a thread per factory ([`Threads::Factory`]).
//!
//! [`Kernel::compose`] generates the entry point, `@compute fn <name>`: it computes the
//! thread's index, returns when it lies beyond the chunk's `factories * n` threads (`n`
//! from the kernel's [`Threads`], see [`Threads::wgsl_count`]) and calls the body. A
//! shader therefore declares no `@compute` entry of its own; composing one that does, or
//! that lacks its body function, fails with an error naming the kernel.

use crate::layout::{self as l, GpuStruct, wgsl_prelude};
use crate::world::{Dims, World, stride};

/// Threads per workgroup of every kernel (`WORKGROUP` in the shaders).
pub const WORKGROUP: u32 = 64;

/// Every buffer a kernel can bind. The binding number is the variant's index, the same
/// in every kernel; the WGSL global has the name of the [`World`] field it mirrors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Buf {
    // Uniforms.
    Params,
    Chunk,
    // The scenario, read-only and shared by every chunk.
    Boxes,
    Trucks,
    Machines,
    Routes,
    Waypoints,
    Stock,
    Spawns,
    Faults,
    RayDirs,
    // Per-factory state, one buffer per chunk of factories.
    Pos,
    Vel,
    Cargo,
    Health,
    Proposal,
    Blocked,
    Candidate,
    Events,
    Totals,
    Reward,
    Neighbours,
    Cells,
    HumanPos,
    Walk,
    Shuttle,
    Bricks,
    Owner,
    Clock,
    Stats,
    Obs,
    Actions,
    /// GPU-only scratch: what `advance_clock` asks of `reset_factories`.
    Requests,
}

use Buf::*;

/// The scenario's arrays.
pub const SCENARIO: [Buf; 9] = [Boxes, Trucks, Machines, Routes, Waypoints, Stock, Spawns, Faults, RayDirs];
/// Every per-factory buffer.
pub const STATE: [Buf; 22] = [
    Pos, Vel, Cargo, Health, Proposal, Blocked, Candidate, Events, Totals, Reward, Neighbours, Cells, HumanPos,
    Walk, Shuttle, Bricks, Owner, Clock, Stats, Obs, Actions, Requests,
];
/// The per-factory buffers that mirror a [`World`] field (all but `Requests`).
pub const WORLD: [Buf; 21] = [
    Pos, Vel, Cargo, Health, Proposal, Blocked, Candidate, Events, Totals, Reward, Neighbours, Cells, HumanPos,
    Walk, Shuttle, Bricks, Owner, Clock, Stats, Obs, Actions,
];

impl Buf {
    pub fn binding(self) -> u32 {
        self as u32
    }

    /// The WGSL global's name: the `World` field's.
    pub fn name(self) -> &'static str {
        match self {
            Params => "params",
            Chunk => "chunk",
            Boxes => "boxes",
            Trucks => "trucks",
            Machines => "machines",
            Routes => "routes",
            Waypoints => "waypoints",
            Stock => "stock",
            Spawns => "spawns",
            Faults => "faults",
            RayDirs => "ray_dirs",
            Pos => "pos",
            Vel => "vel",
            Cargo => "cargo",
            Health => "health",
            Proposal => "proposal",
            Blocked => "blocked",
            Candidate => "candidate",
            Events => "events",
            Totals => "totals",
            Reward => "reward",
            Neighbours => "neighbours",
            Cells => "cells",
            HumanPos => "human_pos",
            Walk => "walk",
            Shuttle => "shuttle",
            Bricks => "bricks",
            Owner => "owner",
            Clock => "clock",
            Stats => "stats",
            Obs => "obs",
            Actions => "actions",
            Requests => "requests",
        }
    }

    /// WGSL type of one element.
    fn element(self) -> &'static str {
        match self {
            Params => l::Params::NAME,
            Chunk => l::ChunkInfo::NAME,
            Boxes => l::StaticBox::NAME,
            Trucks => l::Truck::NAME,
            Machines => l::MachinePath::NAME,
            Routes => l::HumanRoute::NAME,
            Waypoints | Stock | Spawns | Pos | Vel | Proposal | HumanPos => l::Vec2i::NAME,
            Faults => l::ScheduledFault::NAME,
            RayDirs => "vec4<f32>",
            Cargo | Candidate | Neighbours | Owner => "i32",
            Health => l::Health::NAME,
            Blocked | Actions => "u32",
            Events => l::StepEvents::NAME,
            Totals => l::EventTotals::NAME,
            Reward | Obs => "f32",
            Cells => l::CellStats::NAME,
            Walk => l::Walk::NAME,
            Shuttle => l::Shuttle::NAME,
            Bricks => l::Brick::NAME,
            Clock => l::Clock::NAME,
            Stats => l::FactoryStats::NAME,
            Requests => l::ResetRequest::NAME,
        }
    }

    /// Bytes of one element.
    pub fn element_bytes(self) -> usize {
        use std::mem::size_of;
        match self {
            Params => size_of::<l::Params>(),
            Chunk => size_of::<l::ChunkInfo>(),
            Boxes => size_of::<l::StaticBox>(),
            Trucks => size_of::<l::Truck>(),
            Machines => size_of::<l::MachinePath>(),
            Routes => size_of::<l::HumanRoute>(),
            Waypoints | Stock | Spawns | Pos | Vel | Proposal | HumanPos => size_of::<l::Vec2i>(),
            Faults => size_of::<l::ScheduledFault>(),
            RayDirs => 16,
            Cargo | Candidate | Neighbours | Owner | Blocked | Actions | Reward | Obs => 4,
            Health => size_of::<l::Health>(),
            Events => size_of::<l::StepEvents>(),
            Totals => size_of::<l::EventTotals>(),
            Cells => size_of::<l::CellStats>(),
            Walk => size_of::<l::Walk>(),
            Shuttle => size_of::<l::Shuttle>(),
            Bricks => size_of::<l::Brick>(),
            Clock => size_of::<l::Clock>(),
            Stats => size_of::<l::FactoryStats>(),
            Requests => size_of::<l::ResetRequest>(),
        }
    }

    /// Elements per factory of a per-factory buffer, as [`World`] lays them out.
    pub fn per_factory(self, d: &Dims) -> usize {
        match self {
            Pos | Vel | Cargo | Health | Proposal | Blocked | Candidate | Events | Totals | Reward | Cells => d.lifters,
            Neighbours => stride(d.lifters * d.slots),
            HumanPos | Walk => stride(d.humans),
            Shuttle => stride(d.machines),
            Bricks | Owner => d.bricks,
            Clock | Stats | Requests => 1,
            Obs => d.lifters * d.obs,
            Actions => d.lifters * d.action_words,
            _ => 0,
        }
    }

    pub fn is_uniform(self) -> bool {
        matches!(self, Params | Chunk)
    }
}

/// The bytes of the `World` field a buffer mirrors (`None` for GPU-only buffers).
pub fn world_bytes(w: &World, b: Buf) -> Option<&[u8]> {
    use bytemuck::cast_slice as c;
    Some(match b {
        Pos => c(&w.pos),
        Vel => c(&w.vel),
        Cargo => c(&w.cargo),
        Health => c(&w.health),
        Proposal => c(&w.proposal),
        Blocked => c(&w.blocked),
        Candidate => c(&w.candidate),
        Events => c(&w.events),
        Totals => c(&w.totals),
        Reward => c(&w.reward),
        Neighbours => c(&w.neighbours),
        Cells => c(&w.cells),
        HumanPos => c(&w.human_pos),
        Walk => c(&w.walk),
        Shuttle => c(&w.shuttle),
        Bricks => c(&w.bricks),
        Owner => c(&w.owner),
        Clock => c(&w.clock),
        Stats => c(&w.stats),
        Obs => c(&w.obs),
        Actions => c(&w.actions),
        _ => return None,
    })
}

/// Mutable twin of [`world_bytes`].
pub fn world_bytes_mut(w: &mut World, b: Buf) -> Option<&mut [u8]> {
    use bytemuck::cast_slice_mut as c;
    Some(match b {
        Pos => c(&mut w.pos),
        Vel => c(&mut w.vel),
        Cargo => c(&mut w.cargo),
        Health => c(&mut w.health),
        Proposal => c(&mut w.proposal),
        Blocked => c(&mut w.blocked),
        Candidate => c(&mut w.candidate),
        Events => c(&mut w.events),
        Totals => c(&mut w.totals),
        Reward => c(&mut w.reward),
        Neighbours => c(&mut w.neighbours),
        Cells => c(&mut w.cells),
        HumanPos => c(&mut w.human_pos),
        Walk => c(&mut w.walk),
        Shuttle => c(&mut w.shuttle),
        Bricks => c(&mut w.bricks),
        Owner => c(&mut w.owner),
        Clock => c(&mut w.clock),
        Stats => c(&mut w.stats),
        Obs => c(&mut w.obs),
        Actions => c(&mut w.actions),
        _ => return None,
    })
}

/// How a kernel uses a buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    Read,
    /// Every entry (or, for `obs`, every element of the kernel's part) is written on every
    /// dispatch whatever it held before: kernel tests pre-fill these with a sentinel.
    Write,
    /// Read and written, some entries possibly left as they were.
    Modify,
}

/// What one thread of a kernel stands for; the dispatch runs this many threads per factory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Threads {
    Factory,
    Lifter,
    Human,
    Machine,
    Brick,
    /// slot j = lifter j, human j, machine j and brick j, whichever exist
    EntitySlot,
}

impl Threads {
    pub fn per_factory(self, p: &l::Params) -> u32 {
        match self {
            Threads::Factory => 1,
            Threads::Lifter => p.lifters,
            Threads::Human => p.humans,
            Threads::Machine => p.machines,
            Threads::Brick => p.bricks,
            Threads::EntitySlot => p.bricks.max(p.lifters).max(p.humans).max(p.machines),
        }
    }

    /// [`Threads::per_factory`] as a WGSL expression over `params`, for the generated entry
    /// point.
    pub fn wgsl_count(self) -> &'static str {
        match self {
            Threads::Factory => "1u",
            Threads::Lifter => "params.lifters",
            Threads::Human => "params.humans",
            Threads::Machine => "params.machines",
            Threads::Brick => "params.bricks",
            Threads::EntitySlot => "max(max(params.bricks, params.lifters), max(params.humans, params.machines))",
        }
    }

    /// What one thread stands for, in the generated entry point's comment.
    fn what(self) -> &'static str {
        match self {
            Threads::Factory => "factory",
            Threads::Lifter => "(factory, lifter)",
            Threads::Human => "(factory, human)",
            Threads::Machine => "(factory, machine)",
            Threads::Brick => "(factory, brick)",
            Threads::EntitySlot => "(factory, entity slot)",
        }
    }
}

/// One compute kernel: `shaders/<name>.wgsl`, body `<name>_at`, generated entry point
/// `<name>` (see the module docs).
pub struct Kernel {
    pub name: &'static str,
    source: &'static str,
    /// Helper files it needs besides `common.wgsl` (they use bindings it declares).
    includes: &'static [&'static str],
    pub threads: Threads,
    /// Besides `params` and `chunk`, which every kernel binds.
    pub bindings: &'static [(Buf, Access)],
}

/// `shaders/common.wgsl`, the helpers every kernel includes (public for helper tests).
pub const COMMON: &str = include_str!("../../shaders/common.wgsl");
const NEAREST_ACTIVE: &str = include_str!("../../shaders/nearest_active.wgsl");

macro_rules! shader {
    ($name:literal) => {
        include_str!(concat!("../../shaders/", $name, ".wgsl"))
    };
}

use Access::*;

/// Every kernel, in step order (`reset_factories` belongs to `advance_clock`).
pub const KERNELS: &[Kernel] = &[
    Kernel {
        name: "advance_machines",
        source: shader!("advance_machines"),
        includes: &[],
        threads: Threads::Machine,
        bindings: &[(Machines, Read), (Pos, Read), (HumanPos, Read), (Shuttle, Modify)],
    },
    Kernel {
        name: "advance_humans",
        source: shader!("advance_humans"),
        includes: &[],
        threads: Threads::Human,
        bindings: &[
            (Routes, Read),
            (Waypoints, Read),
            (Machines, Read),
            (Shuttle, Read),
            (Pos, Read),
            (Clock, Read),
            (HumanPos, Modify),
            (Walk, Modify),
        ],
    },
    Kernel {
        name: "propose_moves",
        source: shader!("propose_moves"),
        includes: &[],
        threads: Threads::Lifter,
        bindings: &[(Pos, Read), (Health, Read), (Actions, Read), (Proposal, Write)],
    },
    Kernel {
        name: "resolve_moves",
        source: shader!("resolve_moves"),
        includes: &[],
        threads: Threads::Lifter,
        bindings: &[
            (Boxes, Read),
            (Trucks, Read),
            (Machines, Read),
            (Shuttle, Read),
            (HumanPos, Read),
            (Pos, Read),
            (Proposal, Read),
            (Blocked, Write),
        ],
    },
    Kernel {
        name: "commit_moves",
        source: shader!("commit_moves"),
        includes: &[],
        threads: Threads::Lifter,
        bindings: &[
            (Blocked, Read),
            (Proposal, Read),
            (Pos, Modify),
            (Totals, Modify),
            (Vel, Write),
            (Events, Write),
            (Reward, Write),
        ],
    },
    Kernel {
        name: "choose_picks",
        source: shader!("choose_picks"),
        includes: &[NEAREST_ACTIVE],
        threads: Threads::Lifter,
        bindings: &[(Pos, Read), (Health, Read), (Cargo, Read), (Bricks, Read), (Candidate, Write)],
    },
    Kernel {
        name: "resolve_picks",
        source: shader!("resolve_picks"),
        includes: &[],
        threads: Threads::Lifter,
        bindings: &[
            (Candidate, Read),
            (Cargo, Modify),
            (Bricks, Modify),
            (Events, Modify),
            (Reward, Modify),
            (Totals, Modify),
        ],
    },
    Kernel {
        name: "drop_bricks",
        source: shader!("drop_bricks"),
        includes: &[],
        threads: Threads::Lifter,
        bindings: &[
            (Trucks, Read),
            (Pos, Read),
            (Health, Read),
            (Cargo, Modify),
            (Bricks, Modify),
            (Events, Modify),
            (Reward, Modify),
            (Totals, Modify),
        ],
    },
    Kernel {
        name: "apply_faults",
        source: shader!("apply_faults"),
        includes: &[],
        threads: Threads::Lifter,
        bindings: &[
            (Faults, Read),
            (Pos, Read),
            (Clock, Read),
            (Health, Modify),
            (Vel, Modify),
            (Cargo, Modify),
            (Bricks, Modify),
        ],
    },
    Kernel {
        name: "advance_clock",
        source: shader!("advance_clock"),
        includes: &[],
        threads: Threads::Factory,
        bindings: &[
            (Bricks, Read),
            (Clock, Modify),
            (Stats, Modify),
            (Events, Modify),
            (Reward, Modify),
            (Requests, Write),
        ],
    },
    Kernel {
        name: "reset_factories",
        source: shader!("reset_factories"),
        includes: &[],
        threads: Threads::EntitySlot,
        bindings: &[
            (Spawns, Read),
            (Routes, Read),
            (Waypoints, Read),
            (Machines, Read),
            (Stock, Read),
            (Clock, Read),
            (Requests, Read),
            (Pos, Modify),
            (Vel, Modify),
            (Cargo, Modify),
            (Health, Modify),
            (HumanPos, Modify),
            (Walk, Modify),
            (Shuttle, Modify),
            (Bricks, Modify),
            (Stats, Modify),
        ],
    },
    Kernel {
        name: "assign_owners",
        source: shader!("assign_owners"),
        includes: &[NEAREST_ACTIVE],
        threads: Threads::Brick,
        bindings: &[(Bricks, Read), (Pos, Read), (Health, Read), (Owner, Write)],
    },
    Kernel {
        name: "assign_partitions",
        source: shader!("assign_partitions"),
        includes: &[],
        threads: Threads::Lifter,
        bindings: &[(Pos, Read), (Health, Read), (Neighbours, Write), (Cells, Write)],
    },
    Kernel {
        name: "observe",
        source: shader!("observe"),
        includes: &[],
        threads: Threads::Lifter,
        bindings: &[
            (Trucks, Read),
            (Pos, Read),
            (Vel, Read),
            (Cargo, Read),
            (Health, Read),
            (Bricks, Read),
            (Owner, Read),
            (Cells, Read),
            (Neighbours, Read),
            (Obs, Write),
        ],
    },
    Kernel {
        name: "cast_rays",
        source: shader!("cast_rays"),
        includes: &[],
        threads: Threads::Lifter,
        bindings: &[
            (Boxes, Read),
            (Trucks, Read),
            (Machines, Read),
            (Shuttle, Read),
            (Pos, Read),
            (HumanPos, Read),
            (Bricks, Read),
            (RayDirs, Read),
            (Obs, Write),
        ],
    },
];

/// One step, in the order of [`crate::systems::step_factory`].
pub const STEP: &[&str] = &[
    "advance_machines",
    "advance_humans",
    "propose_moves",
    "resolve_moves",
    "commit_moves",
    "choose_picks",
    "resolve_picks",
    "drop_bricks",
    "apply_faults",
    "advance_clock",
    "reset_factories",
    "assign_owners",
    "assign_partitions",
    "observe",
    "cast_rays",
];

/// [`crate::vecenv::VecEnv::reset`]: every factory restarts (as `reset_factories` does
/// when asked), then the observations.
pub const RESET: &[&str] = &["reset_factories", "assign_owners", "assign_partitions", "observe", "cast_rays"];

pub fn kernel(name: &str) -> Option<&'static Kernel> {
    KERNELS.iter().find(|k| k.name == name)
}

impl Kernel {
    /// Every binding, `params` and `chunk` first.
    pub fn all_bindings(&self) -> Vec<(Buf, Access)> {
        let mut v = vec![(Params, Read), (Chunk, Read)];
        v.extend_from_slice(self.bindings);
        v
    }

    /// The complete WGSL source: the generated prelude, this kernel's binding
    /// declarations, the shared helpers, the kernel's own file and its generated entry
    /// point. Fails, naming the kernel, when the file declares an entry point itself or
    /// lacks its body function.
    pub fn compose(&self) -> anyhow::Result<String> {
        self.check_source()?;
        let mut s = wgsl_prelude();
        s.push_str(&format!("const WORKGROUP: u32 = {WORKGROUP}u;\n"));
        s.push_str("\n// Bindings of this kernel (src/gpu/kernels.rs).\n");
        for (b, access) in self.all_bindings() {
            let space = if b.is_uniform() {
                "uniform".to_string()
            } else {
                format!("storage, {}", if access == Read { "read" } else { "read_write" })
            };
            let ty = if b.is_uniform() { b.element().to_string() } else { format!("array<{}>", b.element()) };
            s.push_str(&format!("@group(0) @binding({}) var<{space}> {}: {ty};\n", b.binding(), b.name()));
        }
        s.push('\n');
        s.push_str(COMMON);
        for inc in self.includes {
            s.push('\n');
            s.push_str(inc);
        }
        s.push('\n');
        s.push_str(self.source);
        s.push('\n');
        s.push_str(&self.entry_point());
        Ok(s)
    }

    /// The body function's name, `<name>_at`.
    pub fn body(&self) -> String {
        format!("{}_at", self.name)
    }

    /// The shader file defines `<name>_at` and no entry point (neither `@compute` nor a
    /// function named like the kernel).
    fn check_source(&self) -> anyhow::Result<()> {
        let (name, body) = (self.name, self.body());
        let defines = |f: &str| {
            self.source.lines().any(|l| {
                l.trim_start().strip_prefix("fn ").is_some_and(|r| r.trim_start().strip_prefix(f).is_some_and(|r| r.trim_start().starts_with('(')))
            })
        };
        if self.source.lines().any(|l| l.trim_start().starts_with("@compute")) || defines(name) {
            anyhow::bail!(
                "kernel {name}: shaders/{name}.wgsl declares its own entry point; the entry `{name}` is generated \
                 (src/gpu/kernels.rs), the shader defines only `fn {body}(…)`"
            );
        }
        if !defines(&body) {
            let params = if self.threads == Threads::Factory { "f: u32" } else { "f: u32, i: u32, id: u32" };
            anyhow::bail!("kernel {name}: shaders/{name}.wgsl defines no `fn {body}({params})`, the rule its generated entry point calls");
        }
        Ok(())
    }

    /// `@compute fn <name>`: the thread's index, the bounds check that [`Self::threads`]
    /// implies, and the call to `<name>_at`.
    fn entry_point(&self) -> String {
        let (name, body) = (self.name, self.body());
        let indent = " ".repeat("fn (".len() + name.len());
        let mut s = format!(
            "// Entry point generated by src/gpu/kernels.rs (Threads::{:?}): one thread per {}.\n\
             @compute @workgroup_size(WORKGROUP)\n\
             fn {name}(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>,\n\
             {indent}@builtin(local_invocation_index) lid: u32) {{\n",
            self.threads,
            self.threads.what(),
        );
        if self.threads == Threads::Factory {
            s.push_str(&format!(
                "    let f = thread_index(wid, groups, lid);\n    \
                 if (f >= chunk.factories) {{\n        return;\n    }}\n    \
                 {body}(f);\n}}\n"
            ));
        } else {
            s.push_str(&format!(
                "    let id = thread_index(wid, groups, lid);\n    \
                 let n = {};\n    \
                 if (id >= chunk.factories * n) {{\n        return;\n    }}\n    \
                 {body}(id / n, id % n, id);\n}}\n",
                self.threads.wgsl_count()
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kernel_with(source: &'static str, threads: Threads) -> Kernel {
        Kernel { name: "try_rule", source, includes: &[], threads, bindings: &[] }
    }

    #[test]
    fn every_kernel_composes_with_one_generated_entry() {
        for k in KERNELS {
            let src = k.compose().unwrap();
            assert_eq!(src.matches("@compute").count(), 1, "kernel {}", k.name);
            assert!(src.contains(&format!("\nfn {}(@builtin(workgroup_id)", k.name)), "kernel {}", k.name);
        }
    }

    #[test]
    fn generated_entry_checks_bounds_and_calls_the_body() {
        let src = kernel_with("fn try_rule_at(f: u32, b: u32, id: u32) {\n}\n", Threads::Brick).compose().unwrap();
        let entry = &src[src.find("@compute").unwrap()..];
        assert!(entry.contains("fn try_rule(@builtin(workgroup_id) wid: vec3<u32>"));
        assert!(entry.contains("\n            @builtin(local_invocation_index) lid: u32) {\n"));
        assert!(entry.contains("let n = params.bricks;\n    if (id >= chunk.factories * n) {"));
        assert!(entry.contains("try_rule_at(id / n, id % n, id);"));
        let src = kernel_with("fn try_rule_at(f: u32) {\n}\n", Threads::Factory).compose().unwrap();
        assert!(src.contains("if (f >= chunk.factories) {\n        return;\n    }\n    try_rule_at(f);\n}\n"));
    }

    #[test]
    fn a_shader_without_its_body_is_refused_by_name() {
        let e = kernel_with("fn try_rule_body(f: u32, i: u32, id: u32) {\n}\n", Threads::Lifter).compose().unwrap_err().to_string();
        assert!(e.contains("kernel try_rule") && e.contains("no `fn try_rule_at(f: u32, i: u32, id: u32)`"), "{e}");
        let e = kernel_with("", Threads::Factory).compose().unwrap_err().to_string();
        assert!(e.contains("kernel try_rule") && e.contains("no `fn try_rule_at(f: u32)`"), "{e}");
    }

    #[test]
    fn a_shader_with_its_own_entry_is_refused_by_name() {
        let own = "@compute @workgroup_size(WORKGROUP)\nfn try_rule(@builtin(workgroup_id) wid: vec3<u32>) {\n}\nfn try_rule_at(f: u32) {\n}\n";
        let e = kernel_with(own, Threads::Factory).compose().unwrap_err().to_string();
        assert!(e.contains("kernel try_rule") && e.contains("declares its own entry point"), "{e}");
        let plain = "fn try_rule(f: u32) {\n}\nfn try_rule_at(f: u32) {\n}\n";
        let e = kernel_with(plain, Threads::Factory).compose().unwrap_err().to_string();
        assert!(e.contains("kernel try_rule") && e.contains("declares its own entry point"), "{e}");
    }
}

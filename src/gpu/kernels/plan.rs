//! The fusion planner: which consecutive kernels of a step one dispatch may run, each
//! thread calling their bodies one after another ([`Pass`], [`may_follow`], [`plan_passes`]).

use super::sizes::{ArraySizes, Grid};
use super::table::Kernel;
use crate::gpu::buffers::Buf;
use crate::gpu::options::ObsStores;
use crate::sim::rules::{Access, Binding, Data, Threads};
use crate::sim::state::Field;

/// One dispatch: one kernel, or consecutive kernels of the step order that the same
/// threads run one body after another ([`plan_passes`]), so that a step launches fewer
/// grids and the fused bodies share the thread's index arithmetic. The entry point of a
/// fused pass is named after its kernels joined by `_then_`.
#[derive(Clone)]
pub struct Pass<'a> {
    /// In step order; at least one.
    pub kernels: Vec<&'a Kernel>,
}

/// Whether `later` may run in the same thread right after `earlier`, with every rule's
/// guarantee that an entity writes only its own entries ([`rules`]) kept: unfused, every
/// thread of `earlier` finishes before any of `later` starts, so fused, no thread may
/// read what another thread's `earlier` writes, nor write what another's `earlier`
/// reads. A thread per factory sees only its own factory ([`rules`]), so factory kernels
/// always fuse; entity kernels fuse when neither reads a field the other writes
/// (`Modify` and `Own` count as both). Two that both `Write` one field may: `Write` is
/// every entry overwritten by its own entity's thread, so each thread still writes its
/// own entries in step order (`observe` and `cast_rays` write the parts of `obs`). So may
/// two that both `Own` one: each thread of either uses only its own entity's entries of
/// it, and no two threads' entries meet (`resolve_picks` and `drop_bricks`, on a lifter's
/// cargo and the brick it carries or wins). A per-ray `cast_rays` has workgroups of its
/// own and fuses with nothing.
///
/// [`rules`]: crate::sim::rules
pub fn may_follow(earlier: &Kernel, later: &Kernel, sizes: &ArraySizes) -> bool {
    if earlier.threads != later.threads || earlier.grid(sizes) != Grid::Entities || later.grid(sizes) != Grid::Entities
    {
        return false;
    }
    if earlier.threads == Threads::Factory {
        return true;
    }
    let reads = |b: &Binding| b.access != Access::Write;
    let writes = |b: &Binding| b.access != Access::Read;
    let private_to_each_thread = |e: &Binding, l: &Binding| e.access == Access::Own && l.access == Access::Own;
    !earlier.bindings.iter().any(|e| {
        later.bindings.iter().any(|l| {
            l.data == e.data && ((writes(e) && reads(l)) || (reads(e) && writes(l))) && !private_to_each_thread(e, l)
        })
    })
}

/// `order` in passes: each kernel joins the pass before it when it may follow every
/// kernel there ([`may_follow`]) and the pass then binds at most `max_storage` storage
/// buffers (the device's `max_storage_buffers_per_shader_stage`).
pub fn plan_passes<'a>(order: &[&'a Kernel], sizes: &ArraySizes, max_storage: u32) -> Vec<Pass<'a>> {
    let mut passes: Vec<Pass<'a>> = vec![];
    for &k in order {
        if let Some(last) = passes.last_mut() {
            let mut joined = last.clone();
            joined.kernels.push(k);
            if last.kernels.iter().all(|e| may_follow(e, k, sizes)) && joined.storage_buffers(sizes) <= max_storage {
                *last = joined;
                continue;
            }
        }
        passes.push(Pass::single(k));
    }
    passes
}

impl<'a> Pass<'a> {
    pub fn single(k: &'a Kernel) -> Self {
        Pass { kernels: vec![k] }
    }

    /// The kernels' names joined by `+`, as the profile names the pass.
    pub fn name(&self) -> String {
        self.names().join("+")
    }

    /// The generated entry point's name: the kernel's own for one kernel.
    pub fn entry(&self) -> String {
        self.names().join("_then_")
    }

    pub(super) fn names(&self) -> Vec<&'static str> {
        self.kernels.iter().map(|k| k.name).collect()
    }

    pub fn threads(&self) -> Threads {
        self.kernels[0].threads
    }

    /// How the pass's threads sit in workgroups when compiled with `sizes`: the first
    /// kernel's layout, in workgroups of [`ArraySizes::staged_obs_rows`] where the pass
    /// writes observations and they are staged ([`ObsStores::Staged`]).
    pub fn grid(&self, sizes: &ArraySizes) -> Grid {
        match self.kernels[0].grid(sizes) {
            Grid::Entities if sizes.obs_stores == ObsStores::Staged && self.written().any(|f| f == Field::Obs) => {
                Grid::ObsRows(sizes.staged_obs_rows)
            }
            grid => grid,
        }
    }

    /// Every kernel's bindings, each buffer once (read-write if any kernel writes it),
    /// `params` and `chunk` first.
    pub fn all_bindings(&self) -> Vec<(Buf, Access)> {
        let mut v = vec![(Buf::Params, Access::Read), (Buf::Chunk, Access::Read)];
        for b in self.kernels.iter().flat_map(|k| k.bindings) {
            let buf = Buf::from(b.data);
            match v.iter_mut().find(|(have, _)| *have == buf) {
                Some((_, access)) if *access != b.access => *access = Access::Modify,
                Some(_) => {}
                None => v.push((buf, b.access)),
            }
        }
        v
    }

    /// The fields some kernel of the pass writes.
    pub fn written(&self) -> impl Iterator<Item = Field> + '_ {
        self.kernels.iter().flat_map(|k| k.bindings).filter_map(|b| match (b.data, b.access) {
            (Data::State(f), Access::Write | Access::Modify | Access::Own) => Some(f),
            _ => None,
        })
    }

    pub fn storage_buffers(&self, sizes: &ArraySizes) -> u32 {
        self.all_bindings().iter().filter(|(b, _)| !b.is_uniform(sizes.uniform_scene)).count() as u32
    }
}

impl Kernel {
    /// Every binding, `params` and `chunk` first.
    pub fn all_bindings(&self) -> Vec<(Buf, Access)> {
        Pass::single(self).all_bindings()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpu::kernels::{KERNELS, kernel};

    fn names(passes: &[Pass]) -> Vec<String> {
        passes.iter().map(Pass::name).collect()
    }

    /// One step's kernels then the observations (the order of `KERNELS`): the two pick
    /// kernels fuse (each lifter's own entries and brick), the factory kernels do, and so
    /// do the three observation kernels that read nothing another writes; with a per-ray
    /// `cast_rays` its neighbours stay apart. Whatever the storage limit, a plan keeps
    /// every kernel once, in order, and no fused pass binds more.
    #[test]
    fn the_step_fuses_the_picks_the_factory_kernels_and_the_observations() {
        let order: Vec<&Kernel> = KERNELS.iter().collect();
        let plan = plan_passes(&order, &ArraySizes::MAX, u32::MAX);
        assert_eq!(
            names(&plan),
            [
                "advance_machines",
                "advance_humans",
                "propose_moves",
                "resolve_moves",
                "commit_moves",
                "choose_picks",
                "resolve_picks+drop_bricks",
                "apply_faults+advance_clock+reset_factories",
                "assign_owners",
                "assign_partitions",
                "observe+cast_rays+mask_moves"
            ]
        );
        let per_ray = ArraySizes { ray_threads: true, ..ArraySizes::MAX };
        assert_eq!(names(&plan_passes(&order, &per_ray, u32::MAX))[10..], ["observe", "cast_rays", "mask_moves"]);
        let all: Vec<&str> = KERNELS.iter().map(|k| k.name).collect();
        let mut fused_at = vec![];
        for max in [0, 8, 12, 16, 18, 20, 24, u32::MAX] {
            let plan = plan_passes(&order, &ArraySizes::MAX, max);
            let flat: Vec<&str> = plan.iter().flat_map(|p| p.names()).collect();
            assert_eq!(flat, all, "at most {max} storage buffers");
            for p in plan.iter().filter(|p| p.kernels.len() > 1) {
                assert!(
                    p.storage_buffers(&ArraySizes::MAX) <= max,
                    "{} binds {} > {max}",
                    p.name(),
                    p.storage_buffers(&ArraySizes::MAX)
                );
            }
            fused_at.push(plan.len());
        }
        assert_eq!(fused_at[0], KERNELS.len(), "nothing fuses where no pass may bind more");
        assert!(fused_at.windows(2).all(|w| w[0] >= w[1]) && fused_at[0] > fused_at[7], "{fused_at:?}");
    }

    /// Fused, every thread runs `earlier` then `later` for its own entity, so a later
    /// kernel may not read what an earlier one writes for other entities, nor overwrite
    /// what an earlier one reads of them.
    #[test]
    fn a_kernel_that_reads_or_overwrites_what_another_thread_uses_is_not_fused() {
        let (k, m) = (|n| kernel(n).unwrap(), &ArraySizes::MAX);
        // resolve_moves reads every lifter's proposal; commit_moves moves the lifters whose
        // positions the other threads' resolve_moves read; observe reads the cells.
        assert!(!may_follow(k("propose_moves"), k("resolve_moves"), m));
        assert!(!may_follow(k("resolve_moves"), k("commit_moves"), m));
        assert!(!may_follow(k("assign_partitions"), k("observe"), m));
        // Both write `obs`, each its own part of it; a thread per factory sees only its own.
        assert!(may_follow(k("observe"), k("cast_rays"), m));
        assert!(may_follow(k("apply_faults"), k("reset_factories"), m));
        // A lifter's cargo, reward and counters, and the brick it wins or holds.
        assert!(may_follow(k("resolve_picks"), k("drop_bricks"), m));
        // choose_picks reads every floor brick, which another thread's resolve_picks may win.
        assert!(!may_follow(k("choose_picks"), k("resolve_picks"), m));
        // Other threads.
        assert!(!may_follow(k("drop_bricks"), k("apply_faults"), m));
        assert!(!may_follow(k("assign_owners"), k("assign_partitions"), m));

        // Each conflict alone, between kernels that share nothing else.
        const READ: &[Binding] = &[Field::Pos.read()];
        const WRITE: &[Binding] = &[Field::Pos.write()];
        const MODIFY: &[Binding] = &[Field::Pos.modify()];
        const OWN: &[Binding] = &[Field::Pos.own()];
        const OBS: &[Binding] = &[Field::Obs.write()];
        let lifter = |bindings| Kernel { name: "try_rule", source: "", threads: Threads::Lifter, bindings };
        let (reads_pos, writes_pos, moves, writes_obs) = (lifter(READ), lifter(WRITE), lifter(MODIFY), lifter(OBS));
        let owns_pos = lifter(OWN);
        assert!(!may_follow(&reads_pos, &writes_pos, m), "a write after another thread's read");
        assert!(!may_follow(&writes_pos, &reads_pos, m), "a read after another thread's write");
        assert!(!may_follow(&moves, &moves, m), "a field both read and written");
        assert!(may_follow(&owns_pos, &owns_pos, m), "entries no other thread touches");
        for other in [&reads_pos, &writes_pos, &moves] {
            assert!(!may_follow(&owns_pos, other, m) && !may_follow(other, &owns_pos, m), "{:?}", other.bindings);
        }
        assert!(may_follow(&reads_pos, &reads_pos, m) && may_follow(&writes_obs, &writes_obs, m));
        assert!(may_follow(&reads_pos, &writes_obs, m) && may_follow(&writes_obs, &moves, m));
        let factory = |bindings| Kernel { threads: Threads::Factory, ..lifter(bindings) };
        assert!(may_follow(&factory(READ), &factory(WRITE), m));
    }
}

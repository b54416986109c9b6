//! The composer: a pass's complete WGSL module, from the generated prelude and
//! declarations, the helper files its kernels call, `put_obs`, the kernels' own files and
//! the generated entry point, each step checking what the shaders may not do.

use super::plan::Pass;
use super::scan::{calls, declares_compute, defines, indexes_obs, indexes_scene};
use super::sizes::{ArraySizes, Grid, WORKGROUP};
use super::table::{COMMON, HELPERS, Kernel, SHARE, SHARED_LOADS};
use crate::gpu::buffers::{Buf, scene_accessor};
use crate::gpu::options::ObsStores;
use crate::gpu::prelude::{wgsl_prelude, wgsl_strides};
use crate::sim::rules::{Access, Threads};

impl Kernel {
    /// The complete WGSL source of this kernel alone ([`Pass::compose`]).
    pub fn compose(&self, sizes: &ArraySizes) -> anyhow::Result<String> {
        Pass::single(self).compose(sizes)
    }

    /// The shader file defines `<name>_at` and no entry point (neither `@compute` nor a
    /// function named like the kernel).
    fn check_source(&self, file: &str, source: &str, grid: Grid) -> anyhow::Result<()> {
        let (name, body) = (self.name, self.body());
        if declares_compute(source) || defines(source, name) {
            anyhow::bail!(
                "kernel {name}: shaders/{file} declares its own entry point; the entry `{name}` is generated \
                 (src/gpu/kernels/entry.rs), the shader defines only `fn {body}(…)`"
            );
        }
        if !defines(source, &body) {
            let params = match (grid, self.threads) {
                (Grid::RayBlocks(_), _) => "f: u32, block: u32, lid: u32",
                (_, Threads::Factory) => "f: u32",
                _ => "f: u32, i: u32, id: u32",
            };
            anyhow::bail!(
                "kernel {name}: shaders/{file} defines no `fn {body}({params})`, the rule its generated entry point calls"
            );
        }
        Ok(())
    }
}

impl Pass<'_> {
    /// The complete WGSL source: the generated prelude, the array sizes, the pass's
    /// binding declarations, the shared helpers, each kernel's own file and the generated
    /// entry point. Fails, naming the kernel, when a file declares an entry point itself
    /// or lacks its body function, or when kernels of other grids share a pass.
    pub fn compose(&self, sizes: &ArraySizes) -> anyhow::Result<String> {
        let grid = self.grid(sizes);
        let sources = self.checked_sources(sizes)?;
        let mut s = self.declarations(sizes, grid);
        let helpers = self.helpers(sizes, &sources)?;
        for (_, helper) in &helpers {
            s.push('\n');
            s.push_str(helper);
        }
        let puts_obs =
            sources.iter().chain(helpers.iter().map(|(_, helper)| helper)).any(|source| source.contains("put_obs("));
        if puts_obs {
            self.check_obs_stores(sizes, grid)?;
            s.push('\n');
            s.push_str(&sizes.put_obs());
        }
        for source in sources {
            s.push('\n');
            s.push_str(source);
        }
        s.push_str(self.in_chunk(sizes, grid)?);
        s.push('\n');
        s.push_str(&self.generated_entry(grid, puts_obs && sizes.obs_stores == ObsStores::Skipped, sizes));
        Ok(sizes.counted(&s))
    }

    /// Each kernel's shader as `sizes` compiles it, once it is checked: it defines its body
    /// and no entry point, reaches `obs` and the scenario arrays only through `put_obs` and
    /// their accessors, and runs on the pass's threads.
    fn checked_sources(&self, sizes: &ArraySizes) -> anyhow::Result<Vec<&'static str>> {
        let mut sources = vec![];
        for k in &self.kernels {
            let (file, source) = k.source(sizes);
            k.check_source(&file, source, k.grid(sizes))?;
            anyhow::ensure!(
                !indexes_obs(source),
                "kernel {}: shaders/{file} indexes `obs` itself; write observations through `put_obs`, which \
                 the observation stores' layout (`ObsStores`) replaces",
                k.name
            );
            if let Some(a) = indexes_scene(source) {
                anyhow::bail!(
                    "kernel {}: shaders/{file} indexes `{array}` itself; read it through `{array}_at`, which reads \
                     a uniform buffer's words where the array is in one",
                    k.name,
                    array = a.name()
                );
            }
            anyhow::ensure!(
                self.kernels.len() == 1 || (k.grid(sizes) == Grid::Entities && k.threads == self.threads()),
                "pass {}: kernel {} runs on other threads than the pass, so it cannot be fused",
                self.name(),
                k.name
            );
            sources.push(source);
        }
        Ok(sources)
    }

    /// What every pass declares before its helpers: the prelude, the workgroup size, the
    /// array sizes, the pass's bindings and an accessor per scenario array bound, the
    /// strides and `shaders/lib/common.wgsl`.
    fn declarations(&self, sizes: &ArraySizes, grid: Grid) -> String {
        let mut s = wgsl_prelude();
        let workgroup = match grid {
            Grid::ObsRows(rows) => rows,
            _ => WORKGROUP,
        };
        s.push_str(&format!("const WORKGROUP: u32 = {workgroup}u;\n"));
        s.push_str(&sizes.wgsl());
        s.push_str("\n// Bindings of this pass (src/gpu/kernels.rs).\n");
        for (b, access) in self.all_bindings() {
            let space = if b.is_uniform(sizes.uniform_scene) {
                "uniform".to_string()
            } else {
                format!("storage, {}", if access == Access::Read { "read" } else { "read_write" })
            };
            s.push_str(&format!(
                "@group(0) @binding({}) var<{space}> {}: {};\n",
                b.binding(),
                b.wgsl_name(sizes.uniform_scene),
                b.wgsl_type(sizes.uniform_scene)
            ));
        }
        s.push_str("\n// Element i of each scenario array bound (src/gpu/buffers.rs scene_accessor).\n");
        for (b, _) in self.all_bindings() {
            if let Buf::Scene(a) = b {
                s.push_str(&scene_accessor(a, sizes.uniform_scene(a)));
            }
        }
        s.push_str("\n// Per-factory strides (src/sim/state.rs).\n");
        s.push_str(&wgsl_strides());
        s.push('\n');
        s.push_str(COMMON);
        s
    }

    /// Each helper file that the kernels' `sources` call, or that a helper they include
    /// calls, as (function, file), once it is checked to reach `obs` and the scenario
    /// arrays only through `put_obs` and their accessors.
    fn helpers(&self, sizes: &ArraySizes, sources: &[&str]) -> anyhow::Result<Vec<(&'static str, &'static str)>> {
        let candidates: Vec<(&str, &str)> = HELPERS
            .iter()
            .copied()
            .chain(
                SHARED_LOADS
                    .iter()
                    .map(|&(function, shared, plain)| (function, if sizes.subgroup_loads { shared } else { plain })),
            )
            .chain([SHARE])
            .collect();
        let mut helpers: Vec<(&str, &str)> = vec![];
        while let Some(&next) = candidates.iter().find(|(function, file)| {
            !helpers.iter().any(|(_, have)| std::ptr::eq(*have, *file))
                && sources.iter().chain(helpers.iter().map(|(_, have)| have)).any(|source| calls(source, function))
        }) {
            helpers.push(next);
        }
        for (function, helper) in &helpers {
            anyhow::ensure!(
                !indexes_obs(helper),
                "pass {}: the helper file of `{function}` (shaders/lib) indexes `obs` itself; write observations \
                 through `put_obs`",
                self.name()
            );
            if let Some(a) = indexes_scene(helper) {
                anyhow::bail!(
                    "pass {}: the helper file of `{function}` (shaders/lib) indexes `{array}` itself; read it \
                     through `{array}_at`",
                    self.name(),
                    array = a.name()
                );
            }
        }
        Ok(helpers)
    }

    /// The observation stores are skipped or staged only in the layouts that support it.
    fn check_obs_stores(&self, sizes: &ArraySizes, grid: Grid) -> anyhow::Result<()> {
        anyhow::ensure!(
            !(sizes.obs_stores == ObsStores::Skipped && grid != Grid::Entities),
            "pass {}: skipping the observation stores times the default layouts only, not a thread per ray \
             nor staged stores",
            self.name()
        );
        anyhow::ensure!(
            sizes.obs_stores != ObsStores::Staged || matches!(grid, Grid::ObsRows(_)),
            "pass {}: observation stores are staged for a thread per lifter only, not a thread per ray: \
             drop --ray-threads or --stage-obs-stores",
            self.name()
        );
        Ok(())
    }

    /// The declaration of `in_chunk` where a kernel shares its loads between a subgroup's
    /// lanes ([`Kernel::shares_loads`]), which needs a thread per entity in workgroups of
    /// [`WORKGROUP`]; nothing otherwise.
    fn in_chunk(&self, sizes: &ArraySizes, grid: Grid) -> anyhow::Result<&'static str> {
        let Some(sharing) = self.kernels.iter().find(|k| k.shares_loads(sizes)) else { return Ok("") };
        anyhow::ensure!(
            grid == Grid::Entities && self.threads() != Threads::Factory,
            "pass {}: kernel {} shares its loads between the lanes of a subgroup, which needs a thread per \
             entity in workgroups of WORKGROUP, not {:?} threads in {grid:?}",
            self.name(),
            sharing.name,
            self.threads()
        );
        Ok("\n// Whether the thread's entity lies in the chunk (src/gpu/kernels.rs Kernel::shares_loads): the\n\
            // threads past it run too, as the chunk's last entity, and write nothing.\n\
            var<private> in_chunk: bool;\n")
    }
}

#[cfg(test)]
mod tests {
    use super::super::scan::indexes_obs;
    use super::super::sizes::COUNTED;
    use super::super::table::kernel_with;
    use super::*;
    use crate::gpu::kernels::{KERNELS, kernel};
    use crate::sim::scenario::SceneArray;

    /// The default step's fused pass that writes the observations.
    fn observation_pass() -> Pass<'static> {
        Pass { kernels: ["observe", "cast_rays", "mask_moves"].map(|k| kernel(k).unwrap()).to_vec() }
    }

    /// Every observation goes through `put_obs`: a store by default; with the stores
    /// skipped, an add to the thread's sum, stored once at the end of the pass's entry.
    /// A shader that indexes `obs` itself is refused by name.
    #[test]
    fn observations_are_written_through_put_obs() {
        let skip = ArraySizes { obs_stores: ObsStores::Skipped, ..ArraySizes::MAX };
        let pass = observation_pass();
        let stored = pass.compose(&ArraySizes::MAX).unwrap();
        assert!(stored.contains("fn put_obs(at: u32, v: f32) {\n    obs[at] = v;\n}") && !stored.contains("obs_sum"));
        let summed = pass.compose(&skip).unwrap();
        assert!(summed.contains("    obs_sum += v;\n") && !summed.contains("obs[at]"), "{summed}");
        assert!(summed.ends_with("    mask_moves_at(id / n, id % n, id);\n    obs[id] = obs_sum;\n}\n"), "{summed}");
        // Only passes that write observations get put_obs, through a helper too.
        assert!(kernel("cast_rays").unwrap().compose(&skip).unwrap().contains("    obs_sum += v;\n"));
        let owners = kernel("assign_owners").unwrap().compose(&skip).unwrap();
        assert!(!owners.contains("put_obs") && !owners.contains("obs_sum"));
        let per_ray = ArraySizes { ray_threads: true, ..skip };
        let e = format!("{:#}", kernel("cast_rays").unwrap().compose(&per_ray).unwrap_err());
        assert!(e.contains("pass cast_rays: skipping the observation stores times the default layouts only"), "{e}");
        let direct = kernel_with("fn try_rule_at(f: u32, i: u32, id: u32) {\n    obs[id] = 1.0;\n}\n", Threads::Lifter);
        let e = format!("{:#}", direct.compose(&ArraySizes::MAX).unwrap_err());
        assert!(e.contains("kernel try_rule: shaders/try_rule.wgsl indexes `obs` itself"), "{e}");
        assert!(!indexes_obs("let nobs[0]") && indexes_obs("x = obs[0];") && indexes_obs("(obs[1])"));
    }

    /// A scenario array is read through its accessor: an index into storage, or its
    /// words in a uniform buffer, each field at its offset and bitcast to its type. A
    /// shader that indexes one itself is refused by name.
    #[test]
    fn scenario_arrays_are_read_through_their_accessors() {
        let resolve = kernel("resolve_moves").unwrap();
        let storage = resolve.compose(&ArraySizes::MAX).unwrap();
        assert!(storage.contains("var<storage, read> move_grid: array<u32>;"), "{storage}");
        assert!(storage.contains("fn move_grid_at(i: u32) -> u32 {\n    return move_grid[i];\n}"), "{storage}");
        let all = ArraySizes { uniform_scene: u32::MAX, ..ArraySizes::MAX };
        let uniform = resolve.compose(&all).unwrap();
        assert!(uniform.contains("var<uniform> move_grid_words: array<vec4<u32>, 4096>;"), "{uniform}");
        assert!(uniform.contains("    return move_grid_words[(i) / 4u][(i) % 4u];"), "{uniform}");
        // StaticBox is 5 words: x0..y1 as i32, then the kind as u32.
        assert!(
            uniform.contains(
                "    let w = i * 5u;\n    return StaticBox(bitcast<i32>(boxes_words[(w + 0u) / 4u][(w + 0u) % 4u]), "
            ) && uniform.contains(", boxes_words[(w + 4u) / 4u][(w + 4u) % 4u]);"),
            "{uniform}"
        );
        assert!(!uniform.contains("var<storage, read> move_grid") && !uniform.contains("move_grid["), "{uniform}");
        // One array in a uniform buffer, the others where they were.
        let grid_only = ArraySizes { uniform_scene: 1 << SceneArray::MoveGrid as u32, ..ArraySizes::MAX };
        let mixed = resolve.compose(&grid_only).unwrap();
        assert!(
            mixed.contains("var<uniform> move_grid_words") && mixed.contains("var<storage, read> boxes:"),
            "{mixed}"
        );
        let rays = kernel("cast_rays").unwrap().compose(&all).unwrap();
        assert!(rays.contains("    return bitcast<vec4<f32>>(ray_dirs_words[i]);"), "{rays}");
        let direct =
            kernel_with("fn try_rule_at(f: u32, i: u32, id: u32) {\n    let b = boxes[id];\n}\n", Threads::Lifter);
        let e = format!("{:#}", direct.compose(&ArraySizes::MAX).unwrap_err());
        assert!(
            e.contains("kernel try_rule: shaders/try_rule.wgsl indexes `boxes` itself; read it through `boxes_at`"),
            "{e}"
        );
        assert_eq!(indexes_scene("let b = boxes_at(0); let c = nboxes[1];"), None);
        assert_eq!(indexes_scene("let t = (trucks[k]);"), Some(SceneArray::Trucks));
    }

    /// `Kernel::shares_loads` looks for the shared-load functions in a kernel's own file,
    /// so no other helper may call one: its pass would get the plain entry point, and the
    /// shuffles would read lanes that do not run.
    #[test]
    fn only_kernels_call_the_shared_loads() {
        for (name, helper) in HELPERS.iter().chain([&SHARE]) {
            for (function, _, _) in SHARED_LOADS {
                assert!(!calls(helper, function), "the helper file of {name} calls {function}");
            }
        }
        assert!(calls("    let o = nearest_active_shared(f, at);", "nearest_active_shared"));
    }

    /// A kernel that shares its loads between a subgroup's lanes runs in every thread of
    /// the dispatch, those past the chunk as its last entity and with `in_chunk` false,
    /// while a kernel fused with it still runs inside the chunk only. Without subgroups
    /// the same kernel compiles with no subgroup builtin or operation.
    #[test]
    fn shared_loads_keep_every_lane_of_a_subgroup_running() {
        let shared = ArraySizes { subgroup_loads: true, ..ArraySizes::MAX };
        let src = kernel("assign_owners").unwrap().compose(&shared).unwrap();
        for line in [
            "@builtin(subgroup_invocation_id) lane: u32, @builtin(subgroup_size) lanes: u32) {",
            "    if (limit == 0u) {\n        return;\n    }\n    let raw = thread_index(wid, groups, lid);\n    \
             in_chunk = raw < limit;\n    let id = min(raw, limit - 1u);\n    subgroup_lane = lane;\n    \
             subgroup_lanes = lanes;\n    assign_owners_at(id / n, id % n, id);\n}",
            "var<private> in_chunk: bool;",
            "subgroupShuffle(",
        ] {
            assert!(src.contains(line), "{line:?} not in\n{src}");
        }
        let plain = kernel("assign_owners").unwrap().compose(&ArraySizes::MAX).unwrap();
        assert!(!plain.contains("@builtin(subgroup") && !plain.contains("subgroupShuffle("), "{plain}");
        assert!(
            plain.contains("fn nearest_active(") && plain.contains("best[k] = nearest_active(f, points[k]);"),
            "{plain}"
        );
        assert!(plain.contains("    let id = min(raw, limit - 1u);\n    assign_owners_at(id / n, id % n, id);\n}"));

        let sharing = kernel_with(
            "fn try_rule_at(f: u32, i: u32, id: u32) {\n    nearest_active_shared(f, array(pos[id], pos[id], pos[id], pos[id]));\n}\n",
            Threads::Lifter,
        );
        let other = Kernel {
            name: "then_rule",
            ..kernel_with("fn then_rule_at(f: u32, i: u32, id: u32) {\n}\n", Threads::Lifter)
        };
        let pass = Pass { kernels: vec![&other, &sharing] }.compose(&shared).unwrap();
        assert!(
            pass.contains("    if (in_chunk) {\n        then_rule_at(id / n, id % n, id);\n    }\n    try_rule_at(id / n, id % n, id);\n}"),
            "{pass}"
        );
        let untouched = kernel("assign_partitions").unwrap().compose(&shared).unwrap();
        assert!(
            !untouched.contains("in_chunk") && untouched.contains("    if (id >= chunk.factories * n) {"),
            "{untouched}"
        );

        let per_factory = kernel_with(
            "fn try_rule_at(f: u32) {\n    nearest_active_shared(f, array<Vec2i, 4>());\n}\n",
            Threads::Factory,
        );
        let e = per_factory.compose(&shared).unwrap_err().to_string();
        assert!(e.contains("kernel try_rule shares its loads") && e.contains("Factory"), "{e}");
    }

    /// With staged stores, the pass that writes observations runs workgroups of the staged
    /// rows, writes into the workgroup's stage and stores the rows after a barrier that
    /// every thread reaches; other passes keep their workgroups and store nothing so.
    #[test]
    fn staged_observations_are_stored_by_the_workgroup() {
        let staged = ArraySizes { obs_stores: ObsStores::Staged, staged_obs_rows: 6, ..ArraySizes::MAX };
        let pass = observation_pass();
        assert_eq!(pass.grid(&staged), Grid::ObsRows(6));
        assert_eq!(pass.grid(&ArraySizes::MAX), Grid::Entities);
        assert_eq!(Grid::ObsRows(6).workgroups(6, 11), 11);
        let src = pass.compose(&staged).unwrap();
        assert!(src.contains("const WORKGROUP: u32 = 6u;\n"), "{src}");
        assert!(src.contains(&format!("var<workgroup> obs_stage: array<f32, {}>;", 6 * staged.obs_len())), "{src}");
        assert!(src.contains("    obs_stage[at - obs_stage_start] = v;\n") && !src.contains("obs[at]"), "{src}");
        let entry = &src[src.find("fn observe_then_cast_rays_then_mask_moves(").unwrap()..];
        assert!(!entry.contains("return"), "a thread that returns would miss the barrier: {entry}");
        let (bodies, stores) = entry.split_once("workgroupBarrier();").unwrap();
        assert!(bodies.contains("    if (id < limit) {\n        observe_at(id / n, id % n, id);\n"), "{entry}");
        assert!(bodies.contains("        mask_moves_at(id / n, id % n, id);\n    }\n"), "{entry}");
        // Only the rows inside the chunk: none for a workgroup past its end, which the
        // two-dimensional fold launches (kernels-tests run that case against the CPU).
        assert!(stores.contains("let words = (min(first + WORKGROUP, max(first, limit)) - first) * STAGED_OBS_LEN;"));
        assert!(stores.contains("obs[obs_stage_start + e] = obs_stage[e];"), "{entry}");
        let owners = kernel("assign_owners").unwrap();
        assert_eq!(Pass::single(owners).grid(&staged), Grid::Entities);
        let src = owners.compose(&staged).unwrap();
        assert!(src.contains("const WORKGROUP: u32 = 64u;\n") && !src.contains("obs_stage"), "{src}");
        let e = format!(
            "{:#}",
            kernel("cast_rays").unwrap().compose(&ArraySizes { ray_threads: true, ..staged }).unwrap_err()
        );
        assert!(e.contains("pass cast_rays: observation stores are staged for a thread per lifter only"), "{e}");
    }

    #[test]
    fn every_kernel_composes_with_one_generated_entry() {
        for k in KERNELS {
            let src = k.compose(&ArraySizes::MAX).unwrap();
            assert_eq!(src.matches("@compute").count(), 1, "kernel {}", k.name);
            assert!(src.contains(&format!("\nfn {}(@builtin(workgroup_id)", k.name)), "kernel {}", k.name);
        }
    }

    /// With constant counts, every use of the counted `params` fields, in the rules, the
    /// helpers, the strides and the entry points, is the constant; a longer name that
    /// begins with one (`params.lifter_radius`) is left as it is.
    #[test]
    fn constant_counts_replace_every_counted_field_and_only_those() {
        let counted = ArraySizes { constant_counts: true, ..ArraySizes::MAX };
        let mut replaced = 0;
        for k in KERNELS {
            let (plain, src) = (k.compose(&ArraySizes::MAX).unwrap(), k.compose(&counted).unwrap());
            for (field, constant) in COUNTED {
                assert!(
                    !src.contains(&format!("{field} ")) && !src.contains(&format!("{field};")),
                    "kernel {}",
                    k.name
                );
                replaced += plain.matches(field).count() - src.matches(field).count();
                assert!(src.matches(constant).count() >= plain.matches(field).count(), "kernel {}", k.name);
            }
        }
        assert!(replaced > 30, "only {replaced} uses of the counted fields were replaced");
        let src = kernel_with(
            "fn try_rule_at(f: u32) {\n    let r = params.lifter_radius + params.rays_x + params.rays;\n}\n",
            Threads::Factory,
        )
        .compose(&counted)
        .unwrap();
        assert!(src.contains("let r = params.lifter_radius + params.rays_x + COUNT_RAYS;"), "{src}");
    }

    /// its one entry point calls every body in step order after one bounds check.
    #[test]
    fn a_fused_pass_binds_the_union_and_calls_each_body_in_turn() {
        let pass = Pass { kernels: ["observe", "cast_rays", "mask_moves"].map(|n| kernel(n).unwrap()).to_vec() };
        let src = pass.compose(&ArraySizes::MAX).unwrap();
        assert_eq!(src.matches("@compute").count(), 1);
        let entry = &src[src.find("@compute").unwrap()..];
        assert!(entry.contains("fn observe_then_cast_rays_then_mask_moves(@builtin(workgroup_id)"), "{entry}");
        let calls = "    observe_at(id / n, id % n, id);\n    cast_rays_at(id / n, id % n, id);\n    mask_moves_at(id / n, id % n, id);\n}\n";
        assert!(entry.ends_with(calls) && entry.matches("return;").count() == 1, "{entry}");
        assert_eq!(src.matches("var<storage, read_write> obs:").count(), 1);
        assert_eq!(src.matches("var<storage, read> pos:").count(), 1);
        assert!(src.contains("var<storage, read_write> unsafe_moves:"), "{src}");
        assert_eq!(src.matches("\nfn ray_box(").count(), 1, "a helper is included once");
        let bound: Vec<Buf> = pass.all_bindings().iter().map(|(b, _)| *b).collect();
        for k in &pass.kernels {
            assert!(k.all_bindings().iter().all(|(b, _)| bound.contains(b)), "kernel {}", k.name);
        }
        let e = Pass { kernels: vec![kernel("observe").unwrap(), kernel("assign_owners").unwrap()] }
            .compose(&ArraySizes::MAX)
            .unwrap_err()
            .to_string();
        assert!(e.contains("pass observe+assign_owners: kernel assign_owners runs on other threads"), "{e}");
    }

    #[test]
    fn a_shader_without_its_body_is_refused_by_name() {
        let e = kernel_with("fn try_rule_body(f: u32, i: u32, id: u32) {\n}\n", Threads::Lifter)
            .compose(&ArraySizes::MAX)
            .unwrap_err()
            .to_string();
        assert!(e.contains("kernel try_rule") && e.contains("no `fn try_rule_at(f: u32, i: u32, id: u32)`"), "{e}");
        let e = kernel_with("", Threads::Factory).compose(&ArraySizes::MAX).unwrap_err().to_string();
        assert!(e.contains("kernel try_rule") && e.contains("no `fn try_rule_at(f: u32)`"), "{e}");
    }

    #[test]
    fn a_shader_with_its_own_entry_is_refused_by_name() {
        let own = "@compute @workgroup_size(WORKGROUP)\nfn try_rule(@builtin(workgroup_id) wid: vec3<u32>) {\n}\nfn try_rule_at(f: u32) {\n}\n";
        let e = kernel_with(own, Threads::Factory).compose(&ArraySizes::MAX).unwrap_err().to_string();
        assert!(e.contains("kernel try_rule") && e.contains("declares its own entry point"), "{e}");
        let plain = "fn try_rule(f: u32) {\n}\nfn try_rule_at(f: u32) {\n}\n";
        let e = kernel_with(plain, Threads::Factory).compose(&ArraySizes::MAX).unwrap_err().to_string();
        assert!(e.contains("kernel try_rule") && e.contains("declares its own entry point"), "{e}");
    }
}

//! The helpers of `shaders/common.wgsl` against their Rust originals, on edge values: the
//! counter RNG, the exact integer square root and the 64-bit product compare; and
//! `shaders/lib/shared_loads/share.wgsl` on its own, in subgroups full and not.

use crate::support::gpu;
use lifters::gpu::GpuContext;
use lifters::gpu::kernels::{COMMON, SHARE, WORKGROUP};
use lifters::sim::consts::ISQRT_U32_LIMIT;
use lifters::sim::rng::{RngKey, Sequence, draw};
use wgpu::util::DeviceExt as _;

const ENTRY: &str = r#"
@group(0) @binding(0) var<storage, read> input: array<vec4<i32>>;
@group(0) @binding(1) var<storage, read_write> output: array<vec4<u32>>;

@compute @workgroup_size(WORKGROUP)
fn helpers(@builtin(global_invocation_id) gid: vec3<u32>) {
    let t = gid.x;
    if (t >= arrayLength(&input)) {
        return;
    }
    let v = input[t];
    let w = bitcast<vec4<u32>>(v);
    let r = draw(w.x, w.y, w.z, w.w, w.x ^ w.w, t);
    let s = u32(isqrt(v.x));
    let su = isqrt_u32(w.y % ISQRT_U32_LIMIT);
    let p = mul_wide(v.x, v.y);
    // b and d as positive denominators.
    let less = select(0u, 1u, fraction_less(v.x, max(abs(v.y), 1), v.z, max(abs(v.w), 1)));
    output[2u * t] = vec4<u32>(r, s, less, su);
    output[2u * t + 1u] = vec4<u32>(p.x, p.y, 0u, 0u);
}
"#;

/// One test (~100 lines): it builds the edge cases, runs them in one dispatch and
/// compares each helper's results, in that order.
#[test]
fn common_helpers_match_rust() {
    let Some(ctx) = gpu("common helpers") else { return };
    let edge = [
        0,
        1,
        -1,
        2,
        3,
        46_340,
        46_341,
        65_535,
        65_536,
        1_600_000_000,
        -1_600_000_000,
        i32::MAX,
        i32::MIN + 1,
        800_000_000,
        799_999_999,
        // isqrt_u32 near its largest argument (ray_circle's discriminant reaches 64 000²).
        4_096_000_000u32 as i32,
        4_095_999_999u32 as i32,
        (ISQRT_U32_LIMIT - 1) as i32,
    ];
    let mut cases: Vec<[i32; 4]> = vec![];
    for &a in &edge {
        for &b in &edge {
            cases.push([a, b, b, a]);
            cases.push([a, b, -a.wrapping_add(1), b.wrapping_sub(1)]);
        }
    }
    let mut rng = Sequence::new(3, lifters::sim::consts::STREAM_TEST);
    for _ in 0..4000 {
        cases.push([rng.next_u32() as i32, rng.next_u32() as i32, rng.next_u32() as i32, rng.next_u32() as i32]);
        // Near-equal fractions: a/b against (a·k ± 1)/(b·k).
        let (a, b, k) = (rng.range_i32(-40_000, 40_000), rng.range_i32(1, 40_000), rng.range_i32(1, 40_000));
        cases.push([a, b, a * k + rng.range_i32(-1, 1), b * k]);
        // Squares and their neighbours, where an estimate off by one shows.
        let root = rng.range_i32(0, 65_534) as u32;
        for n in [root * root, root * root - root.min(1), root * root + 1] {
            cases.push([a, n as i32, k, b]);
        }
    }
    let src =
        format!("{}const WORKGROUP: u32 = {WORKGROUP}u;\n{COMMON}\n{ENTRY}", lifters::gpu::prelude::wgsl_prelude());
    let out: Vec<[u32; 4]> = bytemuck::cast_slice(&run_once(
        &ctx,
        &src,
        "helpers",
        &[bytemuck::cast_slice(&cases)],
        &vec![0; cases.len() * 32],
        cases.len() as u32,
        WORKGROUP,
    ))
    .to_vec();
    for (t, c) in cases.iter().enumerate() {
        let [a, b, x, y] = *c;
        let w = c.map(|v| v as u32);
        let key = RngKey { seed: w[0], factory: w[1], episode: w[2], step: w[3], stream: w[0] ^ w[3], item: t as u32 };
        let (got, wide) = (out[2 * t], out[2 * t + 1]);
        assert_eq!(got[0], draw(key), "draw({key:?})");
        assert_eq!(got[1] as i32, lifters::sim::geometry::isqrt(a), "isqrt({a})");
        let n = w[1] % ISQRT_U32_LIMIT;
        assert_eq!(got[3], n.isqrt(), "isqrt_u32({n})");
        let p = a as i64 * b as i64;
        assert_eq!(((wide[0] as u64) << 32 | wide[1] as u64) as i64, p, "mul_wide({a}, {b})");
        let (bd, yd) = (b.unsigned_abs().max(1) as i64, y.unsigned_abs().max(1) as i64);
        let less = (a as i64) * yd < (x as i64) * bd;
        assert_eq!(got[2] == 1, less, "{a}/{bd} < {x}/{yd}");
    }
}

/// `entry` of `src` run once over `threads` threads in workgroups of `workgroup`: the
/// `inputs` bound read-only at 0, 1, …, then a read-write buffer holding `output` at the
/// next binding, whose contents come back.
fn run_once(
    ctx: &GpuContext,
    src: &str,
    entry: &str,
    inputs: &[&[u8]],
    output: &[u8],
    threads: u32,
    workgroup: u32,
) -> Vec<u8> {
    let d = &ctx.device;
    let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(entry),
        source: wgpu::ShaderSource::Wgsl(src.into()),
    });
    let pipeline = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(entry),
        layout: None,
        module: &module,
        entry_point: Some(entry),
        compilation_options: Default::default(),
        cache: None,
    });
    let storage = |contents: &[u8], usage| {
        d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: None,
            contents,
            usage: wgpu::BufferUsages::STORAGE | usage,
        })
    };
    let buffers: Vec<wgpu::Buffer> = inputs
        .iter()
        .map(|b| storage(b, wgpu::BufferUsages::empty()))
        .chain([storage(output, wgpu::BufferUsages::COPY_SRC)])
        .collect();
    let size = output.len() as u64;
    let staging = d.create_buffer(&wgpu::BufferDescriptor {
        label: Some("staging"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let entries: Vec<wgpu::BindGroupEntry> = buffers
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() })
        .collect();
    let group = d.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &pipeline.get_bind_group_layout(0),
        entries: &entries,
    });
    let mut enc = d.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &group, &[]);
        pass.dispatch_workgroups(threads.div_ceil(workgroup), 1, 1);
    }
    enc.copy_buffer_to_buffer(buffers.last().unwrap(), 0, &staging, 0, size);
    ctx.queue.submit([enc.finish()]);
    staging.slice(..).map_async(wgpu::MapMode::Read, |r| r.expect("mapping"));
    d.poll(wgpu::PollType::wait_indefinitely()).unwrap();
    staging.slice(..).get_mapped_range().unwrap().to_vec()
}

/// Each thread stands for entity `t % per` of factory `t / per` (threads past the last
/// run as the last, as the generated entry points do, and write nothing) and walks the
/// `count` objects of its factory through `share`: `seen` gets, per thread, the object
/// each index `j` brought (NOT_SEEN if none, SEEN_TWICE if more than one round held it),
/// whether the subgroup counted as full, and its size.
const SHARE_ENTRY: &str = r#"
const SEEN_TWICE: u32 = 0xfffffffeu;
@group(0) @binding(0) var<storage, read> setup: array<u32>;
@group(0) @binding(1) var<storage, read> objects: array<u32>;
@group(0) @binding(2) var<storage, read_write> seen: array<u32>;

@compute @workgroup_size(WORKGROUP)
fn share_test(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(subgroup_invocation_id) lane: u32,
    @builtin(subgroup_size) lanes: u32) {
    subgroup_lane = lane;
    subgroup_lanes = lanes;
    let per = setup[0];
    let count = setup[1];
    let threads = setup[2];
    let t = min(gid.x, threads - 1u);
    let s = share(t / per, count);
    let out = t * (count + 2u);
    for (var r = 0u; r < s.rounds; r++) {
        let v = objects[share_index(s, r)];
        for (var j = 0u; j < count; j++) {
            let holder = share_holder(s, r, j);
            let got = subgroupShuffle(v, u32(max(holder, 0)));
            if (gid.x < threads && holder >= 0) {
                seen[out + j] = select(SEEN_TWICE, got, seen[out + j] == NOT_SEEN);
            }
        }
    }
    let full = subgroupAdd(1u) == subgroup_lanes;
    if (gid.x < threads) {
        seen[out + count] = select(0u, 1u, full);
        seen[out + count + 1u] = lanes;
    }
}
"#;

/// `share` hands every lane each object of its own factory once, from the lane that
/// loaded it, for subgroups spanning one factory or several, and in subgroups that are
/// not full, which fall back to loading for themselves: workgroups of 4 threads, smaller
/// than a subgroup on lavapipe (8 lanes) or any GPU, reach that path, which the
/// rules' workgroups of 64 never do on lavapipe.
#[test]
fn share_hands_each_lane_its_factorys_objects() {
    let Some(ctx) = gpu("share") else { return };
    if !ctx.device.features().contains(wgpu::Features::SUBGROUP) {
        println!("share: skipped (the adapter has no subgroups, so nothing shares loads)");
        return;
    }
    const NOT_SEEN: u32 = u32::MAX;
    for workgroup in [WORKGROUP, 4] {
        let src = format!(
            "const WORKGROUP: u32 = {workgroup}u;\nconst NOT_SEEN: u32 = {NOT_SEEN}u;\n{}\n{SHARE_ENTRY}",
            SHARE.1
        );
        for (per, count, factories) in [(6, 4, 37), (1, 5, 13), (3, 12, 11), (7, 1, 9), (64, 3, 2)] {
            let threads = per * factories;
            let objects: Vec<u32> = (0..count * factories).map(|k| 1000 + 7 * k).collect();
            let stride = (count + 2) as usize;
            let seen = run_once(
                &ctx,
                &src,
                "share_test",
                &[bytemuck::cast_slice(&[per, count, threads]), bytemuck::cast_slice(&objects)],
                bytemuck::cast_slice(&vec![NOT_SEEN; threads as usize * stride]),
                threads,
                workgroup,
            );
            let seen: &[u32] = bytemuck::cast_slice(&seen);
            for t in 0..threads {
                let row = &seen[t as usize * stride..][..stride];
                let (f, lanes) = (t / per, row[count as usize + 1]);
                let case =
                    format!("workgroups of {workgroup}, {per} threads and {count} objects a factory, thread {t}");
                for j in 0..count {
                    assert_eq!(row[j as usize], objects[(f * count + j) as usize], "{case}: object {j} (factory {f})");
                }
                // Every lane of a dispatched workgroup runs (the ones past the threads as the
                // last), so a subgroup is full unless the workgroup is smaller.
                let full = row[count as usize] == 1;
                assert_eq!(
                    full,
                    workgroup >= lanes,
                    "{case}: a subgroup of {lanes} lanes in a workgroup of {workgroup}, full: {full}"
                );
            }
        }
    }
}

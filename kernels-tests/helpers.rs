//! The helpers of `shaders/common.wgsl` against their Rust originals, on edge values: the
//! counter RNG, the exact integer square root and the 64-bit product compare.

use crate::support::gpu;
use lifters::gpu::kernels::{COMMON, WORKGROUP};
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
    let d = &ctx.device;
    let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("helpers"),
        source: wgpu::ShaderSource::Wgsl(src.into()),
    });
    let pipeline = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("helpers"),
        layout: None,
        module: &module,
        entry_point: Some("helpers"),
        compilation_options: Default::default(),
        cache: None,
    });
    let input = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("input"),
        contents: bytemuck::cast_slice(&cases),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let size = (cases.len() * 32) as u64;
    let output = d.create_buffer(&wgpu::BufferDescriptor {
        label: Some("output"),
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let staging = d.create_buffer(&wgpu::BufferDescriptor {
        label: Some("staging"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let group = d.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: input.as_entire_binding() },
            wgpu::BindGroupEntry { binding: 1, resource: output.as_entire_binding() },
        ],
    });
    let mut enc = d.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &group, &[]);
        pass.dispatch_workgroups((cases.len() as u32).div_ceil(WORKGROUP), 1, 1);
    }
    enc.copy_buffer_to_buffer(&output, 0, &staging, 0, size);
    ctx.queue.submit([enc.finish()]);
    staging.slice(..).map_async(wgpu::MapMode::Read, |r| r.expect("mapping"));
    d.poll(wgpu::PollType::wait_indefinitely()).unwrap();
    let out: Vec<[u32; 4]> = bytemuck::cast_slice(&staging.slice(..).get_mapped_range().unwrap()).to_vec();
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

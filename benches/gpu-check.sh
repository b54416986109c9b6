#!/usr/bin/env bash
# One script for a machine with a GPU and no Rust toolchain: every GPU figure in one run.
#
#   benches/gpu-check.sh build          # on the Rust machine, from the repository root:
#                                       # builds the binaries, strips them and packs
#                                       # gpu-check/bundle.tar.xz (about 26 MiB with the
#                                       # Vulkan loader), which the GPU machine gets
#   benches/gpu-check.sh run [--allow-software]
#                                       # on the GPU machine, from a checkout of the same
#                                       # revision with gpu-check/ beside it
#
# `run` checks that the adapter is a real GPU (llvmpipe is refused unless
# --allow-software, the lavapipe rehearsal), then runs the GPU tests (kernels-tests/,
# the learner's GPU rollout included) with LIFTERS_REQUIRE_GPU=1, the per-decision and the
# device-resident bench of paper-6 at 4096, 16384 and 65536 factories with the
# per-kernel split (and at the largest size with each layout flag that
# `lifters bench --list-gpu-layouts` lists too), and a PPO run
# of GPU_CHECK_DECISIONS decisions (1 M by default) on GPU_CHECK_FACTORIES factories
# (4096), and prints one table. Logs and JSON land in
# gpu-check/out/ (or $OUT when set, as on the device machine).
set -euo pipefail
cd "$(dirname "$0")/.."
bundle=gpu-check
mode=${1:-}

case "$mode" in
build)
    cargo build --release
    # The GPU test executable, as cargo test --no-run builds it.
    mapfile -t tests < <(cargo test --release --no-run --message-format=json 2>/dev/null |
        python3 -c '
import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == "kernels":
        print(m["target"]["name"], m["executable"])
')
    [ "${#tests[@]}" -eq 1 ] || { echo "gpu-check: expected the kernels test binary, got: ${tests[*]}" >&2; exit 1; }
    rm -rf "$bundle/bin" && mkdir -p "$bundle/bin"
    strip -o "$bundle/bin/lifters" target/release/lifters
    for t in "${tests[@]}"; do
        read -r name exe <<<"$t"
        strip -o "$bundle/bin/$name" "$exe"
    done
    # The Vulkan loader, for a GPU machine that has the driver but not the loader.
    loader=$(ldconfig -p | awk '/libvulkan\.so\.1 /{print $NF; exit}')
    if [ -n "$loader" ]; then cp -L "$loader" "$bundle/bin/libvulkan.so.1"; fi
    git rev-parse HEAD >"$bundle/bin/REVISION"
    tar -C "$bundle" -cf - bin | xz -T0 -6 >"$bundle/bundle.tar.xz"
    rm -rf "$bundle/bin"
    echo "gpu-check: $(du -h "$bundle/bundle.tar.xz" | cut -f1) in $bundle/bundle.tar.xz for revision $(git rev-parse --short HEAD)"
    ;;
run)
    allow_software=${2:-}
    out=${OUT:-$bundle/out}
    mkdir -p "$out"
    work=$(mktemp -d)
    tar -C "$work" -xJf "$bundle/bundle.tar.xz"
    bin="$work/bin"
    if [ "$(git rev-parse HEAD 2>/dev/null || true)" != "$(cat "$bin/REVISION")" ]; then
        echo "gpu-check: warning: the bundle was built at $(cat "$bin/REVISION"), this checkout is another revision" >&2
    fi
    # The system's loader first; the bundled one only where there is none.
    export LD_LIBRARY_PATH="${LD_LIBRARY_PATH:+$LD_LIBRARY_PATH:}$bin"
    export CARGO_MANIFEST_DIR="$PWD" LIFTERS_REQUIRE_GPU=1
    XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-$(mktemp -d)}
    chmod 700 "$XDG_RUNTIME_DIR"
    export XDG_RUNTIME_DIR

    # Vulkan, the API the kernel tests and every figure are about: without it wgpu may
    # take NVIDIA through GL, or Mesa's llvmpipe.
    export WGPU_BACKEND=${WGPU_BACKEND:-vulkan}
    # A container set up for compute alone may have NVIDIA's Vulkan driver library but no
    # ICD file naming it; the loader then sees only llvmpipe.
    icds=$(ls /usr/share/vulkan/icd.d /usr/local/share/vulkan/icd.d /etc/vulkan/icd.d 2>/dev/null | tr '\n' ' ' || true)
    nvidia_lib=$( (ldconfig -p || /sbin/ldconfig -p) 2>/dev/null | awk '/libGLX_nvidia\.so\.0 / && !f {print $NF; f = 1}' || true)
    if [[ "$icds" != *nvidia* && -n "$nvidia_lib" && -z "${VK_ICD_FILENAMES:-}${VK_DRIVER_FILES:-}" ]]; then
        printf '{"file_format_version": "1.0.0", "ICD": {"library_path": "%s", "api_version": "1.3"}}\n' \
            "$nvidia_lib" >"$work/nvidia_icd.json"
        export VK_ICD_FILENAMES="$work/nvidia_icd.json"
        echo "gpu-check: no NVIDIA Vulkan ICD file (have: ${icds:-none}); wrote one for $nvidia_lib"
    fi
    limit() { timeout --kill-after=5 "$1" "${@:2}"; }
    if ! limit 45 "$bin/lifters" bench --backend gpu --resident --lifters 6 --factories 64 --seconds 0.1 --json \
        >"$out/adapter.json" 2>"$out/adapter.log"; then
        echo "gpu-check: no Vulkan adapter opens ($(tail -1 "$out/adapter.log")); ICD files: ${icds:-none}; libGLX_nvidia: ${nvidia_lib:-none}" >&2
        exit 1
    fi
    adapter=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["adapter"])' "$out/adapter.json")
    echo "gpu-check: adapter $adapter"
    if [[ "$adapter" == *llvmpipe* && "$allow_software" != "--allow-software" ]]; then
        echo "gpu-check: $adapter is Mesa's software rasteriser, not a GPU (pass --allow-software to rehearse on it); ICD files: ${icds:-none}; libGLX_nvidia: ${nvidia_lib:-none}" >&2
        exit 1
    fi
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader >"$out/nvidia-smi.txt" 2>/dev/null || true

    # Each step has a time limit, so that one that hangs or runs long still leaves the
    # others' figures and the table inside one call of a device tool (600 s on this
    # project's): at most 45 + 150 + 13 × 15 + 125 = 515 s by default with the seven
    # layouts of today (13 benches: two per size, and one per layout), and 5 s more for
    # each of the 16 steps that has to be killed (595 s in all).
    status=0
    tests_line() { grep -E "^test result" "$1" | tail -1 | sed 's/^test result: //; s/; finished.*//'; }
    for t in kernels; do
        tests_s=${GPU_CHECK_TESTS_S:-150}
        if limit "$tests_s" "$bin/$t" --test-threads 1 >"$out/$t.log" 2>&1; then :; else
            case $? in 124 | 137) printf '\ntest result: timed out after %s s; see %s.log\n' "$tests_s" "$t" >>"$out/$t.log" ;; esac
            status=1
        fi
        echo "gpu-check: $t: $(tests_line "$out/$t.log")"
    done

    # One process per size and mode, so that a size that runs long loses its own figure.
    # At the largest size the resident step also runs in each layout that
    # `lifters bench --list-gpu-layouts` lists (a mode named by its flag's word), each
    # slower on lavapipe or not yet measured on a GPU (`GpuLayout` in
    # src/gpu/options.rs says why each was built), to decide on a GPU whether it should
    # be the default there; `--unfused` also gives a split that times each rule.
    bench_s=${GPU_CHECK_BENCH_S:-15}
    IFS=, read -r -a sizes <<<"${GPU_CHECK_SIZES:-4096,16384,65536}"
    "$bin/lifters" bench --list-gpu-layouts >"$work/layouts.tsv"
    mapfile -t layouts < <(cut -f1 "$work/layouts.tsv")
    rm -f "$out"/bench-*.json "$out"/bench-*.log
    for f in "${sizes[@]}"; do
        modes=(plain resident)
        [ "$f" = "${sizes[-1]}" ] && modes+=("${layouts[@]}")
        for mode in "${modes[@]}"; do
            case $mode in
            plain) flag= ;;
            resident) flag=--resident ;;
            *) flag="--resident --$mode" ;;
            esac
            log="$out/bench-$mode-$f.log"
            if limit "$bench_s" "$bin/lifters" bench --backend gpu $flag --lifters 6 --factories "$f" --seconds 3 \
                --json >"$out/bench-$mode-$f.json" 2>"$log"; then :; else
                case $? in 124 | 137) echo "gpu-check: timed out after $bench_s s" >>"$log" ;; esac
                status=1
            fi
        done
    done

    decisions=${GPU_CHECK_DECISIONS:-1000000}
    factories=${GPU_CHECK_FACTORIES:-4096}
    train_limit=${GPU_CHECK_TRAIN_S:-125}
    runs="$work/runs"
    rm -f "$out/train-metrics.csv"
    start=$(date +%s.%N)
    if limit "$train_limit" "$bin/lifters" train --config configs/ppo.yaml --scenario paper-6 --backend gpu \
        --factories "$factories" --max-steps "$decisions" --runs-dir "$runs" --run-id gpu-check >"$out/train.log" 2>&1; then
        train_s=$(python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.1f}')" "$start" "$(date +%s.%N)")
    else
        case $? in 124 | 137) train_s="timed out after $train_limit s" ;; *) train_s=failed ;; esac
        status=1
    fi
    cp "$runs/gpu-check/metrics.csv" "$out/train-metrics.csv" 2>/dev/null || true

    python3 - "$out" "$adapter" "$train_s" "$decisions" "$factories" "${sizes[*]}" "$work/layouts.tsv" <<'PY'
import glob, json, os, re, sys
out, adapter, train_s, decisions, factories, sizes, layouts_tsv = sys.argv[1:]
def rows(mode):
    found = {}
    for name in glob.glob(f"{out}/bench-{mode}-*.json"):
        # Not another mode whose name begins with this one's (plain, plain-loads).
        if not re.fullmatch(rf"bench-{re.escape(mode)}-\d+\.json", os.path.basename(name)):
            continue
        try:
            found.update({r["factories"]: r for r in json.load(open(name))["rows"]})
        except (OSError, ValueError, KeyError):
            pass
    return found
plain, resident = rows("plain"), rows("resident")
# `lifters bench --list-gpu-layouts`: the flag's word (the mode), option=value, the kernel
# the layout changes most, what it does.
layouts = [line.rstrip("\n").split("\t") for line in open(layouts_tsv) if line.strip()]
def result(name):
    try:
        lines = [l for l in open(f"{out}/{name}.log") if l.startswith("test result")]
        return ";".join(lines[-1].strip().replace("test result: ", "").split(";")[:2])
    except (OSError, IndexError):
        return f"no test result (see {name}.log)"
print(f"\n| figure | value |\n| --- | --- |")
print(f"| adapter | {adapter} |")
for t in ("kernels",):
    print(f"| {t} tests | {result(t)} |")
for f in sorted({int(x) for x in sizes.split() if x.isdigit()} | set(plain) | set(resident)):
    p = plain.get(f, {}).get("agent_steps_per_s")
    r = resident.get(f, {}).get("agent_steps_per_s")
    fmt = lambda x: f"{x:.3g}" if x else "- (see its log)"
    print(f"| paper-6 × {f}: agent-steps/s per decision / device-resident | {fmt(p)} / {fmt(r)} |")
def pass_ms(row, kernel):
    """The time of the pass that runs `kernel`, named where other kernels share it."""
    for name, t in row.get("kernel_seconds") or []:
        if kernel in name.split("+"):
            return f"{t * 1e3:.2f} ms" + ("" if name == kernel else f" ({name})")
    return "-"
# Each layout with the kernel it changes most, whose pass time is shown beside the default's.
for mode, _, kernel, what in layouts:
    for f, r in sorted(rows(mode).items()):
        base = resident.get(f, {})
        ratio = f", {r['agent_steps_per_s'] / base['agent_steps_per_s']:.2f}× the default" if base else ""
        rows_note = f" ({r['staged_obs_rows']} lifters a workgroup)" if r.get("staged_obs_rows") else ""
        if mode == "plain-loads":
            rows_note = f" (the default shares them: {'yes' if base.get('subgroup_loads') else 'no'})"
        print(f"| paper-6 × {f}: device-resident, {what}{rows_note} | {r['agent_steps_per_s']:.3g}{ratio}; "
              f"{kernel} {pass_ms(r, kernel)} per decision (default {pass_ms(base, kernel)}) |")
# The split per rule from the --unfused run where it has one, else the default's, whose
# fused passes are named `a+b`.
timed = [(mode, f, r) for mode, found in (("unfused", rows("unfused")), ("default", resident))
         for f, r in sorted(found.items()) if r.get("kernel_seconds")]
if timed:
    mode = timed[0][0]
    _, f, top = max((t for t in timed if t[0] == mode), key=lambda t: t[1])
    split = sorted(top["kernel_seconds"], key=lambda k: -k[1])
    total = sum(t for _, t in split) or 1.0
    print(f"| kernel split at {f} factories, {mode} (ms per decision) | " +
          ", ".join(f"{k} {t * 1e3:.2f} ({100 * t / total:.0f} %)" for k, t in split[:6]) + " |")
try:
    print(f"| PPO, {decisions} decisions on {factories} factories | {train_s} s, {int(decisions) / float(train_s):.3g} decisions/s |")
except ValueError:
    try:
        reached = [l.split(",")[0] for l in open(f"{out}/train-metrics.csv")][1:][-1]
    except (OSError, IndexError):
        reached = "no metrics row"
    print(f"| PPO, {decisions} decisions on {factories} factories | {train_s} (train.log; last metrics step: {reached}) |")
try:
    held = [l.strip() for l in open(f"{out}/train.log") if l.startswith("device memory:")]
except OSError:
    held = []
# What burn's allocator held against PPO's plan for its update (NetworkConfig::update_floats_per_row).
print(f"| PPO device memory | {held[-1][len('device memory: '):] if held else '- (see train.log)'} |")
PY
    exit $status
    ;;
*)
    echo "usage: benches/gpu-check.sh build | run [--allow-software]" >&2
    exit 2
    ;;
esac

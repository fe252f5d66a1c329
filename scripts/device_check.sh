#!/usr/bin/env bash
# One script for a machine with a real GPU (the `device` tool): build, run the GPU parity
# tests, the backend benches, `swimnet bench` on both backends, and the right-hand side of
# the three large networks (10⁴, 3.2·10⁴, 10⁵ nodes: time, memory estimate, host↔device
# bytes and submissions per right-hand side) on the GPU and the CPU, and the GPU's anchor
# solve dense against iterative (device conjugate gradients) and the coupling sweeps on the
# device against the host's, and the network's forces made on the device against the host;
# the figures go to $OUT
# (default ./device-figures). Meant to finish within 8 minutes: each later step is skipped
# once 5½ (the large networks), 6⅔ (the sweep variants, 60 s each at most) or 7⅓ minutes
# (the network-force variants, 45 s each) have passed (see $OUT/skipped.txt). Run from the repository root.
set -uo pipefail
OUT="${OUT:-./device-figures}"
mkdir -p "$OUT"
export CARGO_TERM_COLOR=never
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/swimnet-xdg}"; mkdir -p "$XDG_RUNTIME_DIR"
nvidia-smi > "$OUT/nvidia-smi.txt" 2>&1 || true
cargo build --release --locked --all-targets > "$OUT/build.txt" 2>&1 || { tail -30 "$OUT/build.txt"; exit 1; }
./target/release/swimnet info --json > "$OUT/info.json" 2>&1
./target/release/swimnet info
for cfg in lattice_1e4 large_lattice lattice_1e5; do
  ./target/release/swimnet info "configs/$cfg.toml" --json > "$OUT/info_$cfg.json" 2>&1
done
cargo test --release --locked --test gpu_parity -- --nocapture > "$OUT/parity.txt" 2>&1; echo "parity rc=$?" >> "$OUT/parity.txt"
grep -E "test result|sums|block|cpu |skipped|panicked|node velocities|moved state|anchors:" "$OUT/parity.txt"
timeout 150 cargo bench --bench backends -- --warm-up-time 1 --measurement-time 2 > "$OUT/bench_backends.txt" 2>&1
grep -E "time:|thrpt:|^point|^surface" "$OUT/bench_backends.txt" | head -60
./target/release/swimnet bench --backend cpu --json > "$OUT/bench_cpu.json" 2>&1; cat "$OUT/bench_cpu.json"
./target/release/swimnet bench --backend gpu --json > "$OUT/bench_gpu.json" 2>&1; cat "$OUT/bench_gpu.json"
# The large networks, GPU first (what the device is for), each step bounded.
for backend in gpu cpu; do
  for cfg in lattice_1e4 large_lattice lattice_1e5; do
    if [ "$SECONDS" -gt 330 ]; then echo "$backend $cfg: skipped at ${SECONDS} s" >> "$OUT/skipped.txt"; continue; fi
    timeout 90 ./target/release/swimnet bench "configs/$cfg.toml" --backend "$backend" --rhs-only --repeat 2 --json \
      > "$OUT/rhs_${cfg}_${backend}.json" 2> "$OUT/rhs_${cfg}_${backend}.err"
    echo "$backend $cfg rc=$? at ${SECONDS} s"; cat "$OUT/rhs_${cfg}_${backend}.json"
  done
done
# Where the coupling sweeps run on the GPU: on the device with both inverses kept there
# (what `auto` takes on a hardware f64 GPU), on the host with the dense anchor solve, on the
# host with the anchors' conjugate gradients on the device (what `auto` took before, from
# 1 000 anchors on: solve::anchors::DEVICE_ITERATIVE_FROM_ANCHORS).
for cfg in lattice_1e4 large_lattice; do
  for variant in device:dense host:dense host:iterative; do
    sweeps="${variant%%:*}"; solver="${variant##*:}"
    if [ "$SECONDS" -gt 400 ]; then echo "gpu $cfg $variant: skipped at ${SECONDS} s" >> "$OUT/skipped.txt"; continue; fi
    printf '\n[run.coupling]\nanchor_solver = "%s"\nsweeps = "%s"\n' "$solver" "$sweeps" | cat "configs/$cfg.toml" - > "$OUT/${cfg}_${sweeps}_${solver}.toml"
    timeout 60 ./target/release/swimnet bench "$OUT/${cfg}_${sweeps}_${solver}.toml" --backend gpu --rhs-only --repeat 3 --json \
      > "$OUT/rhs_${cfg}_gpu_${sweeps}_${solver}.json" 2> "$OUT/rhs_${cfg}_gpu_${sweeps}_${solver}.err"
    echo "gpu $cfg sweeps $sweeps, anchors $solver rc=$? at ${SECONDS} s"; cat "$OUT/rhs_${cfg}_gpu_${sweeps}_${solver}.json"
  done
done
# Where the network's forces are made on the GPU (run.network_forces; `auto` takes the
# device on a hardware f64 GPU): the device against the host, on the two largest networks.
for cfg in large_lattice lattice_1e5; do
  for forces in host device; do
    if [ "$SECONDS" -gt 440 ]; then echo "gpu $cfg forces $forces: skipped at ${SECONDS} s" >> "$OUT/skipped.txt"; continue; fi
    sed "/^\[run\]\$/a network_forces = \"$forces\"" "configs/$cfg.toml" > "$OUT/${cfg}_forces_${forces}.toml"
    timeout 45 ./target/release/swimnet bench "$OUT/${cfg}_forces_${forces}.toml" --backend gpu --rhs-only --repeat 2 --json \
      > "$OUT/rhs_${cfg}_gpu_forces_${forces}.json" 2> "$OUT/rhs_${cfg}_gpu_forces_${forces}.err"
    echo "gpu $cfg network forces on the $forces rc=$? at ${SECONDS} s"; cat "$OUT/rhs_${cfg}_gpu_forces_${forces}.json"
  done
done
cat "$OUT/skipped.txt" 2>/dev/null || true

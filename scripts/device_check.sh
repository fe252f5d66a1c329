#!/usr/bin/env bash
# One script for a machine with a real GPU (the `device` tool): build, run the GPU parity
# tests, the backend benches and `swimnet bench` on both backends, and write the figures to
# $OUT (default ./device-figures). Run from the repository root.
set -uo pipefail
OUT="${OUT:-./device-figures}"
mkdir -p "$OUT"
export CARGO_TERM_COLOR=never
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/swimnet-xdg}"; mkdir -p "$XDG_RUNTIME_DIR"
nvidia-smi > "$OUT/nvidia-smi.txt" 2>&1 || true
cargo build --release --locked --all-targets > "$OUT/build.txt" 2>&1 || { tail -30 "$OUT/build.txt"; exit 1; }
./target/release/swimnet info --json > "$OUT/info.json" 2>&1
./target/release/swimnet info
cargo test --release --locked --test gpu_parity -- --nocapture > "$OUT/parity.txt" 2>&1; echo "parity rc=$?" >> "$OUT/parity.txt"
grep -E "test result|sums|block|cpu |skipped|panicked" "$OUT/parity.txt"
timeout 240 cargo bench --bench backends -- --warm-up-time 1 --measurement-time 3 > "$OUT/bench_backends.txt" 2>&1
grep -E "time:|thrpt:|^point|^surface" "$OUT/bench_backends.txt" | head -60
./target/release/swimnet bench --backend cpu --json > "$OUT/bench_cpu.json" 2>&1; cat "$OUT/bench_cpu.json"
./target/release/swimnet bench --backend gpu --json > "$OUT/bench_gpu.json" 2>&1; cat "$OUT/bench_gpu.json"

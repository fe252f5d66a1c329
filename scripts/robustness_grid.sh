#!/usr/bin/env bash
# The robustness grid of issue 9: E ∈ {0.1, 1, 2.5, 5, 10, 25, 50, 100} mPa × η ∈ {0.1, 1, 10, ∞}
# mPa·s × dissolution off/on, t = 0 … 2.5 s, the paper's 6 × 12 × 12 network with a coarse
# swimmer (body 30 vertices, flagellum 4 × 16). One folder per case under OUT/runs, a case
# whose summary says "completed" is skipped, a killed one is resumed; at the end
# OUT/table.csv holds one row per case (wall time, steps per rotation, deepest penetration,
# min/mean speed, break-free time, status).
#
#   scripts/robustness_grid.sh OUT [JOBS]        (JOBS concurrent runs, default 1)
#
# Needs the release binary (cargo build --release) and python3 for the table. For a smoke
# test: GRID_T_END=0.004 GRID_ONLY=E100_etainf scripts/robustness_grid.sh /tmp/grid
set -euo pipefail
out=${1:?usage: scripts/robustness_grid.sh OUT [JOBS]}
jobs=${2:-1}
t_end=${GRID_T_END:-2.5}
only=${GRID_ONLY:-}
here="$(cd "$(dirname "$0")/.." && pwd)"
bin="$here/target/release/swimnet"
mkdir -p "$out/configs" "$out/runs"
threads=$(( $(nproc) / jobs )); [ "$threads" -ge 1 ] || threads=1
cases=()
for e in 0.1 1 2.5 5 10 25 50 100; do
  for eta in 0.1 1 10 inf; do
    for d in false true; do
      id="E${e}_eta${eta}_diss${d}"
      cat > "$out/configs/$id.toml" <<TOML
# robustness grid case $id (scripts/robustness_grid.sh)
[mesh]
body_vertices = 30
flagellum_around = 4
flagellum_along = 16

[network]
stiffness = $e
viscosity = $eta
dissolution = $d

[run]
t_end = $t_end
vtk_interval = 0.0
checkpoint_interval = 0.1
output_interval = 0.002
backend = "cpu"
TOML
      case "$id" in *"$only"*) cases+=("$id") ;; esac
    done
  done
done
one() {
  local id=$1 dir="$out/runs/$1"
  if [ -f "$dir/summary.json" ] && grep -q '"status": "completed"' "$dir/summary.json"; then
    return 0
  fi
  if [ -f "$dir/checkpoint.bin" ]; then
    RAYON_NUM_THREADS=$threads "$bin" resume "$dir" -q > "$out/runs/$id.log" 2>&1 || true
  else
    RAYON_NUM_THREADS=$threads "$bin" run "$out/configs/$id.toml" --out "$dir" --force -q > "$out/runs/$id.log" 2>&1 || true
  fi
}
export -f one; export out bin threads
printf '%s\n' "${cases[@]}" | xargs -P "$jobs" -I{} bash -c 'one {}'
python3 - "$out" <<'PY'
import csv, json, os, sys
out = sys.argv[1]
rows = []
for id in sorted(os.listdir(os.path.join(out, "runs"))):
    p = os.path.join(out, "runs", id, "summary.json")
    if not os.path.isfile(p):
        continue
    s = json.load(open(p))
    e, eta, d = id.split("_")
    rows.append({
        "E_mPa": e[1:], "eta_mPa_s": eta[3:], "dissolution": d[4:], "status": s["status"],
        "t_s": s["t_s"], "wall_s": round(s["wall_seconds"], 1),
        "steps_per_rotation": s["steps_per_motor_rotation"],
        "rejected": s["steps_rejected"], "max_penetration_um": s.get("max_penetration_um"),
        "min_speed_norm": s["min_speed_norm"], "mean_speed_norm": s["mean_speed_norm"],
        "break_free_time_s": s["break_free_time_s"], "links_destroyed": s["links_destroyed"],
        "message": s.get("message"),
    })
with open(os.path.join(out, "table.csv"), "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(rows[0].keys()) if rows else ["status"])
    w.writeheader()
    w.writerows(rows)
print(f"{len(rows)} cases in {out}/table.csv; completed: {sum(r['status'] == 'completed' for r in rows)}")
PY

#!/usr/bin/env bash
# Deterministic speed figures: instruction counts from valgrind's callgrind, which stay the
# same for the same binary and inputs however loaded the machine is (wall times do not).
#
#   bash scripts/bench-instructions.sh            # a table
#   bash scripts/bench-instructions.sh --json     # one JSON object (keys below)
#   bash scripts/bench-instructions.sh --check    # the table, then exit 1 when a figure passes
#                                                 # its committed threshold (bench/instructions.json)
# Every mode also writes the JSON object to target/bench-instructions.json.
#
# Per arm (paper: the 2-link paper arm, 6dof: the bundled UR5e-class arm, 7dof: the 7-DOF
# test arm) it counts, with `cobot-track instructions` (a hidden command that runs each piece
# once inside a function of its own):
#   - one closed-loop run of each controller with its full log, and bare mj_step replaying
#     that run's generalized forces along the same path: closed_over_bare_instructions;
#   - the nominal model torque H a + C v + G + D qd: model_torque_instructions per call;
#   - one learning iteration (episode and tuner update): learning_iteration_instructions,
#     also per physics step.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
mode="${1:-table}"
command -v valgrind >/dev/null || { echo "bench-instructions: valgrind is needed (apt-get install valgrind)" >&2; exit 2; }
cargo build --release --quiet
bin="target/release/cobot-track"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

# arm  run-scenario  learning-scenario  controllers
arms=(
  "paper scenarios/paper_sine.toml scenarios/paper_learn.toml PD,PDR,CT,PDRF"
  "6dof scenarios/cobot_sine.toml scenarios/cobot_learn.toml PD,PDR,CT"
  "7dof tests/scenarios/arm7_sine.toml bench/scenarios/arm7_learn.toml PD,PDR,CT"
)
calls=20000

# Inclusive instruction count of the function whose name contains $2 in callgrind file $1.
inclusive() {
  callgrind_annotate --inclusive=yes "$1" 2>/dev/null \
    | awk -v f="$2" 'index($0, f) { gsub(",", "", $1); print $1; exit }'
}

# Runs `cobot-track instructions ARGS...` under callgrind; prints the JSON it wrote, and
# leaves the profile in $tmp/cg.
counted() {
  valgrind --tool=callgrind --callgrind-out-file="$tmp/cg" "$bin" instructions "$@" \
    2>"$tmp/vg.err" || { cat "$tmp/vg.err" >&2; exit 1; }
}

rows="$tmp/rows.tsv"
: >"$rows"
for spec in "${arms[@]}"; do
  read -r arm run learn ctrls <<<"$spec"
  IFS=',' read -r -a names <<<"$ctrls"
  for c in "${names[@]}"; do
    json="$(counted "$run" --controller "$c")"
    steps="$(python3 -c 'import json,sys; print(json.loads(sys.argv[1])["closed_loop"]["physics_steps"])' "$json")"
    same="$(python3 -c 'import json,sys; print(json.loads(sys.argv[1])["closed_loop"]["replay_same_path"])' "$json")"
    closed="$(inclusive "$tmp/cg" count_closed_loop)"
    bare="$(inclusive "$tmp/cg" bare_replay_steps)"
    printf '%s\tloop\t%s\t%s\t%s\t%s\t%s\n' "$arm" "$c" "$closed" "$bare" "$steps" "$same" >>"$rows"
  done
  counted "$run" --model-torque-calls "$calls" >/dev/null
  printf '%s\tmodel\t%s\t%s\n' "$arm" "$(inclusive "$tmp/cg" count_model_torque)" "$calls" >>"$rows"
  json="$(counted "$learn" --learning "$learn")"
  steps="$(python3 -c 'import json,sys; print(json.loads(sys.argv[1])["learning_iteration_physics_steps"])' "$json")"
  printf '%s\tlearn\t%s\t%s\n' "$arm" "$(inclusive "$tmp/cg" count_learning_iteration)" "$steps" >>"$rows"
done

# Pinocchio's rnea from Python on the 7-DOF arm, when the cross-check's venv is there
# (scripts/pinocchio-check.sh makes it): instructions per call less the Python loop's, and
# less a trivial binding call too.
pin_py="${PINOCCHIO_VENV:-.venv-pin}/bin/python"
if [ -x "$pin_py" ]; then
  n=20000
  for what in rnea noop trivial; do
    PYTHONHASHSEED=0 valgrind --tool=callgrind --callgrind-out-file="$tmp/cg.pin" "$pin_py" \
      bench/pinocchio_instructions.py "$what" "$n" 2>"$tmp/vg.err" >/dev/null \
      || { cat "$tmp/vg.err" >&2; exit 1; }
    total="$(grep -E '^summary:' "$tmp/cg.pin" | awk '{print $2}')"
    printf '7dof\tpin\t%s\t%s\t%s\n' "$what" "$total" "$n" >>"$rows"
  done
fi

# Which copy of the tree's per-step recursions ran (docs/speed.md): the committed thresholds
# are the AVX2 copy's.
simd="$("$bin" instructions tests/scenarios/arm7_sine.toml | python3 -c 'import json,sys; print(json.load(sys.stdin)["simd_copy"])')"

python3 - "$rows" "$mode" bench/instructions.json "$simd" <<'PY'
import json, sys
rows, mode, committed, simd = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
out = {"closed_over_bare_instructions": {}, "model_torque_instructions": {},
       "learning_iteration_instructions": {}, "per_physics_step": {}, "simd_copy": simd}
pin = {}
for line in open(rows):
    f = line.rstrip("\n").split("\t")
    arm, kind = f[0], f[1]
    out["closed_over_bare_instructions"].setdefault(arm, {})
    out["per_physics_step"].setdefault(arm, {})
    if kind == "loop":
        c, closed, bare, steps, same = f[2], int(f[3]), int(f[4]), int(f[5]), f[6]
        if same != "True":
            sys.exit(f"bench-instructions: {arm} {c}: the replay left the closed loop's path")
        out["closed_over_bare_instructions"][arm][c] = round(closed / bare, 4)
        out["per_physics_step"][arm]["bare_mj_step"] = round(bare / steps)
        out["per_physics_step"][arm][c] = round(closed / steps)
    elif kind == "model":
        out["model_torque_instructions"][arm] = round(int(f[2]) / int(f[3]))
    elif kind == "pin":
        pin.setdefault(arm, {})[f[2]] = (int(f[3]), int(f[4]))
    elif kind == "learn":
        out["learning_iteration_instructions"][arm] = int(f[2])
        out["per_physics_step"][arm]["learning"] = round(int(f[2]) / int(f[3]))
for arm, p in pin.items():
    (r, n), (z, _), (t, _) = p["rnea"], p["noop"], p["trivial"]
    out.setdefault("pinocchio_rnea_instructions", {})[arm] = {
        "minus_python_loop": round((r - z) / n), "minus_trivial_call": round((r - t) / n)}
with open("target/bench-instructions.json", "w") as f:
    f.write(json.dumps(out, indent=1) + "\n")
if mode == "--json":
    print(json.dumps(out))
    sys.exit(0)
print(f"instructions (callgrind), per arm; the tree's recursions ran their {simd} copy")
print(f"{'arm':<6} {'what':<28} {'instructions':>14} {'x bare mj_step':>15}")
for arm, per in out["per_physics_step"].items():
    bare = per.get("bare_mj_step")
    print(f"{arm:<6} {'bare mj_step, per step':<28} {bare:>14,}")
    for c, r in out["closed_over_bare_instructions"][arm].items():
        print(f"{arm:<6} {('closed loop ' + c + ' + log, per step'):<28} {per[c]:>14,} {r:>15.4f}")
    print(f"{arm:<6} {'model torque, per call':<28} {out['model_torque_instructions'][arm]:>14,}")
    print(f"{arm:<6} {'learning iteration':<28} {out['learning_iteration_instructions'][arm]:>14,} {per['learning'] / bare:>15.4f}")
for arm, p in out.get("pinocchio_rnea_instructions", {}).items():
    print(f"{arm:<6} {'Pinocchio rnea from Python':<28} {p['minus_trivial_call']:>14,}"
          f"   (per call, less a trivial binding call; less the loop alone {p['minus_python_loop']:,})")
if mode == "--check":
    limits = json.load(open(committed))
    bad = []
    for arm, per in out["closed_over_bare_instructions"].items():
        for c, r in per.items():
            lim = limits["closed_over_bare_max"].get(arm, {}).get(c)
            if lim is not None and r > lim:
                bad.append(f"{arm} {c}: closed / bare {r:.4f} > {lim}")
    slack = limits["model_torque_slack"]
    for arm, n in out["model_torque_instructions"].items():
        ref = limits["model_torque_instructions"][arm]
        if n > ref * (1 + slack):
            bad.append(f"{arm}: model torque {n} instructions per call > {ref} + {slack:.0%}")
    if bad:
        print("instruction thresholds exceeded:\n  " + "\n  ".join(bad))
        if simd != "avx2":
            print(f"  (these counts are the {simd} copy's: this CPU has no AVX2, or COBOT_TRACK_NO_AVX2"
                  " is set; the committed thresholds are the AVX2 copy's)")
        sys.exit(1)
    print("instruction thresholds (bench/instructions.json): all met")
PY

#!/usr/bin/env bash
# The 4-corner DP test through `ros2 run`: plant, estimator, controller, guidance, metrics and the
# recorder as separate processes, in lockstep simulation unless --realtime.
#
#   scripts/run_4corner.sh [--controller npnv|nplv|l1|ii] [--handling none|mrs|cg|mrs+cg]
#                          [--profile NAME|FILE] [--seed N] [--realtime] [--out DIR]
#                          [--timeout S] [--no-plots] [--hosts SHORE_NS,VESSEL_NS]
#
# --hosts splits the graph across two network namespaces (scripts/netns.sh up makes them): the
# plant, guidance, metrics and recorder on the shore, the estimator and controller on the vessel;
# DDS crosses between them over UDP with subnet discovery.
# Leaves a run directory (default runs/<date>_<controller>_<handling>) with bag/ (rosbag2, MCAP),
# summary.json, metrics.csv, logs/ and the plots; prints the metrics table.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
CONTROLLER=l1
HANDLING=mrs
PROFILE=lab2
SEED=""
MODE=lockstep
OUT=""
TIMEOUT=1800
PLOTS=1
HOSTS=""
usage() { sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
  case "$1" in
    --controller) CONTROLLER="$2"; shift 2 ;;
    --handling) HANDLING="$2"; shift 2 ;;
    --profile) PROFILE="$2"; shift 2 ;;
    --seed) SEED="$2"; shift 2 ;;
    --realtime) MODE=realtime; shift ;;
    --out) OUT="$2"; shift 2 ;;
    --timeout) TIMEOUT="$2"; shift 2 ;;
    --no-plots) PLOTS=0; shift ;;
    --hosts) HOSTS="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "run_4corner: unknown argument '$1'" >&2; usage >&2; exit 2 ;;
  esac
done
case "$CONTROLLER" in npnv|nplv|l1|ii) ;; *) echo "run_4corner: unknown controller '$CONTROLLER'; expected one of npnv, nplv, l1, ii" >&2; exit 2 ;; esac
case "$HANDLING" in none|mrs|cg|mrs+cg) ;; *) echo "run_4corner: unknown handling '$HANDLING'; expected one of none, mrs, cg, mrs+cg" >&2; exit 2 ;; esac

CSAD_SETUP_QUIET=${CSAD_SETUP_QUIET:-1} bash "$ROOT/scripts/setup.sh"
set +u
# shellcheck disable=SC1091
source "$ROOT/.csad_env.sh"
set -u
SHORE_PFX=(); VESSEL_PFX=()
if [ -n "$HOSTS" ]; then
  IFS=, read -r SHORE_NS VESSEL_NS <<< "$HOSTS"
  for ns in "$SHORE_NS" "$VESSEL_NS"; do
    ip netns list 2>/dev/null | grep -qw "$ns" || { echo "run_4corner: no network namespace '$ns' (scripts/netns.sh up)" >&2; exit 2; }
  done
  SHORE_PFX=(ip netns exec "$SHORE_NS"); VESSEL_PFX=(ip netns exec "$VESSEL_NS")
  # Between hosts: discovery on the subnet, and UDP only (two namespaces of one machine would
  # otherwise share memory and the test would not cross the link).
  export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
  export FASTDDS_BUILTIN_TRANSPORTS=${FASTDDS_BUILTIN_TRANSPORTS:-UDPv4}
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( ($$ % 90) + 110 ))}

if [ -f "$PROFILE" ]; then PFILE="$(cd "$(dirname "$PROFILE")" && pwd)/$(basename "$PROFILE")"
else PFILE="$ROOT/config/profiles/$PROFILE.yaml"; fi
[ -f "$PFILE" ] || { echo "run_4corner: unknown profile '$PROFILE' (no $PFILE); profiles: $(ls "$ROOT/config/profiles" | sed 's/.yaml//' | tr '\n' ' ')" >&2; exit 2; }
FEEDBACK=$(python -c "from csad_model.config import ros_parameters as r; print(r('$PFILE','pipeline').get('feedback','estimator'))")

STAMP=$(date +%Y%m%d_%H%M%S)
RUN="${OUT:-$ROOT/runs/${STAMP}_${CONTROLLER}_${HANDLING//+/_}}"
mkdir -p "$RUN/logs"
RUN="$(cd "$RUN" && pwd)"
[ -e "$RUN/bag" ] && { echo "run_4corner: $RUN/bag exists; choose another --out" >&2; exit 2; }

SIM=true; [ "$MODE" = realtime ] && SIM=false
NS=(-r __ns:=/csad)
COMMON=(--params-file "$PFILE" -p "use_sim_time:=$SIM")
REMAP=()
case "$FEEDBACK" in
  measured) REMAP=(-r state/estimate:=sim/measurement) ;;
  truth) REMAP=(-r state/estimate:=state/truth) ;;
esac
CG=false; case "$HANDLING" in *cg) CG=true ;; esac
PLANT_EXTRA=(-p "node.mode:=$MODE")
[ -n "$SEED" ] && PLANT_EXTRA+=(-p "seed:=$SEED")
[ "$FEEDBACK" = truth ] && PLANT_EXTRA+=(-p node.lockstep_wait:=every_step)
# the start barrier: step 0 waits until these nodes say their inputs are connected
WAIT_READY=controller,guidance,metrics; [ "$FEEDBACK" = estimator ] && WAIT_READY="estimator,$WAIT_READY"
PLANT_EXTRA+=(-p "node.wait_ready:=$WAIT_READY")

echo "csad-dp 4-corner: $CONTROLLER with $HANDLING, profile $(basename "$PFILE" .yaml), $MODE, domain $ROS_DOMAIN_ID"
[ -n "$HOSTS" ] && echo "hosts: plant, guidance, metrics, recorder on $SHORE_NS; estimator, controller on $VESSEL_NS"
echo "run directory: $RUN"

declare -A PIDS=()
start() {  # name, then the ros2 run arguments
  local name="$1"; shift
  local pfx=("${SHORE_PFX[@]}")
  case "$name" in estimator|controller) pfx=("${VESSEL_PFX[@]}") ;; esac
  setsid "${pfx[@]}" ros2 run "$@" > "$RUN/logs/$name.log" 2>&1 &
  PIDS[$name]=$!
}
stop_all() {
  local order=(plant estimator controller guidance metrics recorder)
  [ -n "${PIDS[plant]:-}" ] && kill -INT -- "-${PIDS[plant]}" 2>/dev/null && sleep 0.5
  for n in "${order[@]}"; do
    [ -n "${PIDS[$n]:-}" ] && kill -INT -- "-${PIDS[$n]}" 2>/dev/null || true
  done
  local t_end=$(( $(date +%s) + 5 ))
  for n in "${order[@]}"; do
    local p="${PIDS[$n]:-}"; [ -n "$p" ] || continue
    while kill -0 "$p" 2>/dev/null && [ "$(date +%s)" -lt "$t_end" ]; do sleep 0.1; done
    kill -0 "$p" 2>/dev/null && { kill -KILL -- "-$p" 2>/dev/null || true; echo "  $n did not stop in time: killed"; }
  done
  wait 2>/dev/null || true
}
DIED=""
on_exit() { stop_all; }
trap on_exit EXIT
trap 'echo; echo "interrupted"; exit 130' INT TERM

start recorder csad_metrics record -o "$RUN/bag" --ros-args "${NS[@]}" -p "use_sim_time:=$SIM"
start metrics csad_metrics metrics --ros-args "${NS[@]}" "${COMMON[@]}" "${REMAP[@]}" \
  -p "run_dir:=$RUN" -p node.truth:=true -p "node.reference:=$CG"
start guidance csad_guidance four_corner --ros-args "${NS[@]}" "${COMMON[@]}" "${REMAP[@]}"
start controller csad_control controller --ros-args "${NS[@]}" "${COMMON[@]}" "${REMAP[@]}" \
  -p "law:=$CONTROLLER" -p "handling:=$HANDLING"
if [ "$FEEDBACK" = estimator ]; then
  start estimator csad_estimator estimator --ros-args "${NS[@]}" "${COMMON[@]}"
fi
sleep 1
start plant csad_plant plant --ros-args "${NS[@]}" --params-file "$PFILE" "${PLANT_EXTRA[@]}"

t0=$(date +%s)
last=""
while [ ! -f "$RUN/summary.json" ]; do
  for n in "${!PIDS[@]}"; do
    if ! kill -0 "${PIDS[$n]}" 2>/dev/null; then DIED="$n"; break; fi
  done
  if [ -n "$DIED" ]; then
    echo "run_4corner: node '$DIED' died; the last lines of its log ($RUN/logs/$DIED.log):" >&2
    tail -20 "$RUN/logs/$DIED.log" >&2 || true
    exit 1
  fi
  if [ $(( $(date +%s) - t0 )) -gt "$TIMEOUT" ]; then
    echo "run_4corner: no result after $TIMEOUT s; stopping" >&2
    exit 1
  fi
  line=$( (grep -h -o 'progress: .*\|leg [0-9] of [0-9] at t = [0-9.]* s' "$RUN/logs/plant.log" "$RUN/logs/guidance.log" 2>/dev/null || true) | tail -1)
  leg=$( (grep -h -o 'leg [0-9] of [0-9]' "$RUN/logs/guidance.log" 2>/dev/null || true) | tail -1)
  if [ -n "$line" ] && [ "$line" != "$last" ]; then
    echo "  [$(( $(date +%s) - t0 )) s] ${leg:-leg 1 of 5} | $line"
    last="$line"
  fi
  sleep 1
done
sleep 0.5
stop_all
trap - EXIT
echo
python - "$RUN" <<'PY'
import json, sys
s = json.load(open(sys.argv[1] + "/summary.json"))
rows = [("target (estimated pose)", s["metrics"])]
if "metrics_truth" in s: rows.append(("target (true pose)", s["metrics_truth"]))
if "metrics_reference" in s: rows.append(("governed reference", s["metrics_reference"]))
print(f"test {'complete' if s['completed'] else 'INCOMPLETE'} at t = {s['t_end_s']:.2f} s; legs switched at "
      + ", ".join(f"{t:.1f}" for t in s["leg_switch_s"]) + " s")
print(f"| error against | IAE | IAEW | IADC | energy (J) |\n|---|---|---|---|---|")
for name, m in rows:
    t = m["total"]
    print(f"| {name} | {t['iae']:.2f} | {t['iaew']:.2f} | {t['iadc']:.2f} | {t['energy']:.3f} |")
PY
ros2 run csad_metrics evaluate "$RUN" || echo "run_4corner: the recorded bag does not reproduce the live metrics" >&2
if [ "$PLOTS" = 1 ]; then
  ros2 run csad_metrics plot "$RUN" > /dev/null && echo "plots: $RUN/{path,errors,metrics,inputs}.png"
fi
echo "run directory: $RUN"
python -c "import json,sys; sys.exit(0 if json.load(open('$RUN/summary.json'))['completed'] else 3)"

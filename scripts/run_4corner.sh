#!/usr/bin/env bash
# The 4-corner DP test through `ros2 run`: plant, estimator, controller, guidance, metrics (the
# allocator with six thrusters) and the recorder as separate processes, in lockstep simulation
# unless --realtime. The nodes, their parameters and remaps come from the graph's description
# (python -m csad_bringup.pipeline commands); this script only starts and watches them.
#
#   scripts/run_4corner.sh [--controller npnv|nplv|l1|ii] [--handling none|mrs|cg|mrs+cg]
#                          [--profile NAME|FILE] [--seed N] [--realtime] [--out DIR]
#                          [--timeout S] [--no-plots] [--hosts SHORE_NS,VESSEL_NS]
#                          [--live] [--live-port P]
#
# --hosts splits the graph across two network namespaces (scripts/netns.sh up makes them): the
# plant, guidance, metrics and recorder on the shore, the estimator, controller (and allocator)
# on the vessel (the hosts of the graph's description);
# DDS crosses between them over UDP with subnet discovery. --live also serves the live view
# (for the Foxglove app; port 8765, or P, 0 = any free one) from the recorder's process
# (`ros2 run csad_metrics record ... --live`: no reader added to the graph) and prints its
# address.
# Leaves a run directory (default runs/<date>_<controller>_<handling>) with bag/ (rosbag2, MCAP),
# summary.json, metrics.csv, logs/ (one per node, and commands.sh: the ros2 run lines) and the
# plots (thrusters.png too with six thrusters); prints the metrics table.
# Exit: 0 done, 1 a node died or no result in time, 2 bad arguments or a busy domain,
# 3 test incomplete, 4 the bag does not reproduce the live metrics.
{  # the whole script is one block, parsed before it runs: editing the file during a run
   # does not change the run (bash otherwise reads a script as it goes)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
HELP="$ROOT/scripts/run_helpers.py"
CONTROLLER=l1
HANDLING=mrs
PROFILE=lab2
SEED=""
MODE=lockstep
OUT=""
TIMEOUT=1800
PLOTS=1
HOSTS=""
LIVE=0
LIVE_PORT=8765
usage() { awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; }
die() { echo "run_4corner: $*" >&2; exit 2; }
need_value() { [ "$2" -ge 2 ] || { echo "run_4corner: option $1 needs a value" >&2; usage >&2; exit 2; }; }
while [ $# -gt 0 ]; do
  case "$1" in
    --controller|--handling|--profile|--seed|--out|--timeout|--hosts|--live-port) need_value "$1" $# ;;
  esac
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
    --live) LIVE=1; shift ;;
    --live-port) LIVE=1; LIVE_PORT="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "run_4corner: unknown argument '$1'" >&2; usage >&2; exit 2 ;;
  esac
done
case "$CONTROLLER" in npnv|nplv|l1|ii) ;; *) die "unknown controller '$CONTROLLER'; expected one of npnv, nplv, l1, ii" ;; esac
case "$HANDLING" in none|mrs|cg|mrs+cg) ;; *) die "unknown handling '$HANDLING'; expected one of none, mrs, cg, mrs+cg" ;; esac
[[ "$TIMEOUT" =~ ^[0-9]+$ ]] && [ "$TIMEOUT" -gt 0 ] \
  || die "--timeout '$TIMEOUT': expected a positive whole number of seconds"
[ -z "$SEED" ] || [[ "$SEED" =~ ^[0-9]+$ ]] || die "--seed '$SEED': expected a whole number >= 0"
[[ "$LIVE_PORT" =~ ^[0-9]+$ ]] && [ "$LIVE_PORT" -le 65535 ] || die "--live-port '$LIVE_PORT': expected a port number 0..65535"

CSAD_SETUP_QUIET=${CSAD_SETUP_QUIET:-1} bash "$ROOT/scripts/setup.sh"
set +u
# shellcheck disable=SC1091
source "$ROOT/.csad_env.sh"
set -u
SHORE_PFX=(); VESSEL_PFX=()
if [ -n "$HOSTS" ]; then
  IFS=, read -r SHORE_NS VESSEL_NS <<< "$HOSTS"
  for ns in "$SHORE_NS" "$VESSEL_NS"; do
    [ -n "$ns" ] && ip netns list 2>/dev/null | grep -qw -- "$ns" || die "no network namespace '$ns' (scripts/netns.sh up)"
  done
  SHORE_PFX=(ip netns exec "$SHORE_NS"); VESSEL_PFX=(ip netns exec "$VESSEL_NS")
  # Between hosts: discovery on the subnet, and UDP only (two namespaces of one machine would
  # otherwise share memory and the test would not cross the link). The loopback-only transport
  # profile is not for this mode: the nodes are reachable on the hosts' network (README).
  export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
  export FASTDDS_BUILTIN_TRANSPORTS=${FASTDDS_BUILTIN_TRANSPORTS:-UDPv4}
  unset FASTRTPS_DEFAULT_PROFILES_FILE FASTDDS_DEFAULT_PROFILES_FILE
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
if [ "$ROS_AUTOMATIC_DISCOVERY_RANGE" = LOCALHOST ]; then
  # localhost discovery is not isolation: bind every DDS socket to the loopback interface
  export FASTRTPS_DEFAULT_PROFILES_FILE="$ROOT/config/fastdds/loopback.xml"
  export FASTDDS_DEFAULT_PROFILES_FILE="$FASTRTPS_DEFAULT_PROFILES_FILE"
fi

case "$PROFILE" in
  */*|*.yaml|*.yml)
    [ -f "$PROFILE" ] || die "profile file '$PROFILE' does not exist"
    PFILE="$(cd "$(dirname -- "$PROFILE")" && pwd)/$(basename -- "$PROFILE")" ;;
  *)
    PFILE="$ROOT/config/profiles/$PROFILE.yaml"
    [ -f "$PFILE" ] || die "unknown profile '$PROFILE'; expected one of $(cd "$ROOT/config/profiles" && ls -- *.yaml | sed 's/\.yaml$//' | paste -sd' ' | sed 's/ /, /g') or a .yaml file" ;;
esac
python "$HELP" profile "$PFILE" > /dev/null || exit 2

# A ROS domain of our own, its ports below the ephemeral range, and no other graph on it
if [ -n "${ROS_DOMAIN_ID:-}" ]; then
  [[ "$ROS_DOMAIN_ID" =~ ^[0-9]+$ ]] && [ "$ROS_DOMAIN_ID" -le 232 ] || die "ROS_DOMAIN_ID '$ROS_DOMAIN_ID': expected 0..232"
  DMAX=$(( ( $(cut -f1 /proc/sys/net/ipv4/ip_local_port_range 2>/dev/null || echo 32768) - 7650 ) / 250 ))
  [ "$ROS_DOMAIN_ID" -le "$DMAX" ] || echo "run_4corner: warning: domain $ROS_DOMAIN_ID uses UDP ports 7400 + 250 x $ROS_DOMAIN_ID and up, in the ephemeral range (domains 0..$DMAX stay below it)" >&2
  if FOUND=$("${SHORE_PFX[@]}" python "$HELP" domain-free "$ROS_DOMAIN_ID" 6.0); then :; else
    die "domain $ROS_DOMAIN_ID (ROS_DOMAIN_ID) is in use by another graph: $FOUND; stop it or choose another domain"
  fi
else
  read -r DLO DHI < <(python "$HELP" domains) || exit 2
  N=$(( DHI - DLO + 1 )); D=$(( DLO + ($$ % N) )); TRIES=0
  while ! FOUND=$("${SHORE_PFX[@]}" python "$HELP" domain-free "$D" 6.0); do
    TRIES=$(( TRIES + 1 ))
    [ "$TRIES" -lt 8 ] || die "no free ROS domain in $DLO..$DHI after $TRIES tries (last: $D: $FOUND); set ROS_DOMAIN_ID"
    D=$(( DLO + (D - DLO + 1) % N ))
  done
  export ROS_DOMAIN_ID=$D
fi

STAMP=$(date +%Y%m%d_%H%M%S)
RUN="${OUT:-$ROOT/runs/${STAMP}_${CONTROLLER}_${HANDLING//+/_}}"
mkdir -p -- "$RUN/logs"
RUN="$(cd -- "$RUN" && pwd)"
[ -e "$RUN/bag" ] && die "$RUN/bag exists; choose another --out"

# The graph: per node its name, host, delay, flags and `ros2 run` arguments (NUL-separated
# fields, a record ended by an empty field; csad_bringup.pipeline). Values stay data.
PIPE_ARGS=(--profile "$PFILE" --controller "$CONTROLLER" --handling "$HANDLING" --run-dir "$RUN")
[ "$MODE" = realtime ] && PIPE_ARGS+=(--mode realtime)
[ -n "$SEED" ] && PIPE_ARGS+=(--seed "$SEED")
[ "$LIVE" = 1 ] && PIPE_ARGS+=(--live-port "$LIVE_PORT")
python -m csad_bringup.pipeline commands --format nul --shell-file "$RUN/logs/commands.sh" \
  "${PIPE_ARGS[@]}" > "$RUN/logs/commands.nul" \
  || die "cannot describe the graph (python -m csad_bringup.pipeline commands)"
mapfile -d '' -t FIELDS < "$RUN/logs/commands.nul"
NAMES=(); declare -A HOST=() DELAY=() FLAGS=() ARGV=()
i=0
while [ "$i" -lt "${#FIELDS[@]}" ]; do
  n=${FIELDS[i]}; NAMES+=("$n"); HOST[$n]=${FIELDS[i+1]}; DELAY[$n]=${FIELDS[i+2]}
  FLAGS[$n]=",${FIELDS[i+3]},"; i=$(( i + 4 )); ARGV[$n]=$i
  while [ -n "${FIELDS[i]}" ]; do i=$(( i + 1 )); done
  i=$(( i + 1 ))
done
has() { [[ "${FLAGS[$1]}" == *",$2,"* ]]; }   # node, flag
argv_of() {  # node -> the array ARGS: its ros2 run arguments
  local j=${ARGV[$1]}; ARGS=()
  while [ -n "${FIELDS[j]}" ]; do ARGS+=("${FIELDS[j]}"); j=$(( j + 1 )); done
}
for n in "${NAMES[@]}"; do
  if has "$n" address; then   # a view the user asked for: say now when it cannot start
    argv_of "$n"
    CHECK=$(ros2 run "${ARGS[0]}" "${ARGS[1]}" --help 2>&1 >/dev/null) \
      || die "--live: cannot start the live view (ros2 run ${ARGS[0]} ${ARGS[1]}): $(echo "$CHECK" | tail -1)"
    # the view's own library (the recorder's --help does not import it)
    CHECK=$(python -c "import foxglove" 2>&1) \
      || die "--live: cannot start the live view (the Foxglove SDK, foxglove-sdk): $(echo "$CHECK" | tail -1)"
  fi
done

echo "csad-dp 4-corner: $CONTROLLER with $HANDLING, profile $(basename -- "$PFILE" .yaml), $MODE, domain $ROS_DOMAIN_ID"
if [ -n "$HOSTS" ]; then
  on() { local out=(); for n in "${NAMES[@]}"; do [ "${HOST[$n]}" = "$1" ] && ! has "$n" optional && out+=("$n"); done; local IFS=,; echo "${out[*]}" | sed 's/,/, /g'; }
  echo "hosts: $(on shore) on $SHORE_NS; $(on vessel) on $VESSEL_NS"
fi
echo "run directory: $RUN"

declare -A PIDS=()
start() {  # name: its ros2 run arguments from the description, on its host, logged
  local name="$1"
  local pfx=("${SHORE_PFX[@]}")
  [ "${HOST[$name]}" = vessel ] && pfx=("${VESSEL_PFX[@]}")
  argv_of "$name"
  # every node ends with this script, even when it is killed (SIGKILL included): the ros2 run
  # shim and the nodes set PR_SET_PDEATHSIG (CSAD_PARENT_PID: the process they must outlive)
  CSAD_PARENT_PID=$$ setsid "${pfx[@]}" ros2 run "${ARGS[@]}" > "$RUN/logs/$name.log" 2>&1 &
  PIDS[$name]=$!
}
stop_all() {
  # the clock first (nothing more is computed), then the others in start order
  local order=() n
  for n in "${NAMES[@]}"; do has "$n" clock && order+=("$n"); done
  for n in "${order[@]}"; do
    [ -n "${PIDS[$n]:-}" ] && kill -INT -- "-${PIDS[$n]}" 2>/dev/null && sleep 0.5
  done
  for n in "${NAMES[@]}"; do has "$n" clock || order+=("$n"); done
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
  PIDS=()
  python "$HELP" shm-clean || true
}
DIED=""
on_exit() { stop_all; }
trap on_exit EXIT
trap 'echo; echo "interrupted"; exit 130' INT TERM

python "$HELP" shm-clean || true
PROGRESS_LOGS=()
for n in "${NAMES[@]}"; do
  [ "${DELAY[$n]}" = 0 ] || sleep "${DELAY[$n]}"
  start "$n"
  has "$n" progress && PROGRESS_LOGS+=("$RUN/logs/$n.log")
  if has "$n" address; then    # the live view: wait for its address and show it
    log="$RUN/logs/$n.log"
    t_addr=$(( $(date +%s) + 30 ))
    ADDR=""
    while [ -z "$ADDR" ] && [ "$(date +%s)" -lt "$t_addr" ] && kill -0 "${PIDS[$n]}" 2>/dev/null; do
      ADDR=$(grep -m1 -o 'ws://[^ ]*' "$log" 2>/dev/null || true)
      grep -q "live view: cannot start" "$log" 2>/dev/null && break   # said why; go on
      [ -n "$ADDR" ] || sleep 0.2
    done
    if [ -n "$ADDR" ]; then
      echo "live view: $(grep -m1 "^$n: " "$log" | sed "s/^$n: //")"
    else
      echo "run_4corner: the live view did not report an address; the last lines of $log:" >&2
      tail -5 "$log" >&2 || true
    fi
  fi
done

t0=$(date +%s)
last=""
while [ ! -f "$RUN/summary.json" ]; do
  for n in "${!PIDS[@]}"; do
    if ! kill -0 "${PIDS[$n]}" 2>/dev/null; then
      if has "$n" optional; then   # not the test (the live view): say so, go on
        echo "run_4corner: $n ended; the last lines of $RUN/logs/$n.log:" >&2
        tail -5 "$RUN/logs/$n.log" >&2 || true
        unset "PIDS[$n]"; continue
      fi
      DIED="$n"; break
    fi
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
  # the leg (guidance) and the simulated time with the real-time factor (the plant)
  leg=$( (grep -h -o 'leg [0-9]* of [0-9]*' "${PROGRESS_LOGS[@]}" 2>/dev/null || true) | tail -1)
  sim=$( (grep -h -o 'progress: .*' "${PROGRESS_LOGS[@]}" 2>/dev/null || true) | tail -1)
  sim=${sim#progress: }
  line="${leg:-leg 1 of 5}${sim:+ | $sim}"
  if [ -n "$leg$sim" ] && [ "$line" != "$last" ]; then
    echo "  [$(( $(date +%s) - t0 )) s] $line"
    last="$line"
  fi
  sleep 1
done
sleep 0.5
stop_all
trap - EXIT
echo
python "$HELP" summary "$RUN"
RC=0
if ! ros2 run csad_metrics evaluate "$RUN"; then
  echo "run_4corner: the recorded bag does not reproduce the live metrics" >&2
  RC=4
fi
if [ "$PLOTS" = 1 ]; then
  ros2 run csad_metrics plot "$RUN" > /dev/null && echo "plots: $RUN/{path,errors,metrics,inputs}.png"
  # per-thruster thrust and azimuth when the bag has them (six thrusters); nothing otherwise
  ros2 run csad_thrusters plot "$RUN" --if-present > /dev/null \
    && [ -f "$RUN/thrusters.png" ] && echo "thruster plot: $RUN/thrusters.png" || true
fi
echo "run directory: $RUN"
[ "$RC" = 0 ] || exit "$RC"
python "$HELP" completed "$RUN"
exit
}

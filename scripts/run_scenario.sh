#!/usr/bin/env bash
# Runs one scenario on the node graph, each node a separate process started with `ros2 run` through
# its scripts/run_<node>.sh (each controller the automaton's modes use through
# scripts/run_controller.sh), and waits for the scenario monitor's verdict (docs/nodes.md).
#
#   scripts/run_scenario.sh --trajectory NAME --scheme NAME --out DIR
#                           [--realtime-factor F [--realtime-priority P]]
#                           [--params-file EXTRA.yaml ...] [--fault-grace S] [--live-view]
#
# Writes DIR/scenario.yaml (this run's overrides), DIR/logs/<node>.log and, when the recorder is
# installed, the bag DIR/bag. Exit status: 0 the monitor reported completion and every node exited
# 0; 1 the run failed (the monitor's verdict, a node that failed, stopped early or had to be
# killed); 2 bad arguments; 3 a node refused its parameters at start-up; 130/143 interrupted.
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# A shell that starts with SIGINT ignored (a background job of a non-interactive shell) cannot
# trap it, so SIGINT would not stop the run: start again with the default disposition.
if [ -z "${WMR_SIGINT_RESET:-}" ] && [ -n "$(trap -p INT)" ]; then
  export WMR_SIGINT_RESET=1
  exec python3 -c 'import os, signal, sys
signal.signal(signal.SIGINT, signal.SIG_DFL)
os.execvp("bash", ["bash"] + sys.argv[1:])' "${BASH_SOURCE[0]}" "$@"
fi
SCRIPTS="$ROOT/scripts"
STOP_TIMEOUT=5         # s the plant, the supervisor, then the other nodes together, are given to exit after SIGTERM,
                       # then SIGKILL (a node stops within 0.1 s of SIGTERM, node_support.SPIN_SLICE, and
                       # shuts down in about 0.3 s; several seconds on a heavily loaded machine)
RECORDER_STOP_TIMEOUT=10  # s the recorder, last, is given to write what it still holds and close
                          # the bag
RECORDER_READY=15      # s the recorder is given to report that it records
GRAPH_READY=30         # s the nodes are given to offer their services before the supervisor starts
FAULT_GRACE=30         # s a run goes on after a node stopped mid-run, for the monitor's verdict
                       # (--fault-grace; more than the 20 s DDS lease after which a SIGKILLed
                       # controller leaves the graph and the supervisor faults)

# Waits until the services named in argv[3:] are on the graph; argv[1]: timeout [s], argv[2]: the
# PIDs of the nodes started. Exit status 0: all there; 1: one of the nodes has stopped; 3: timeout.
WAIT_FOR_SERVICES='
import os, sys, time
import rclpy
from rclpy.node import Node
timeout, pids, wanted = float(sys.argv[1]), [int(p) for p in sys.argv[2].split()], sys.argv[3:]
rclpy.init(args=["--ros-args", "--disable-rosout-logs"])
node = Node("run_scenario_graph_wait", enable_rosout=False, start_parameter_services=False)
deadline = time.monotonic() + timeout
def alive(pid):
    try:
        os.kill(pid, 0)
        return True
    except OSError:
        return False
status = 0
while True:
    missing = sorted(set(wanted) - {name for name, _ in node.get_service_names_and_types()})
    if not missing:
        break
    if not all(alive(p) for p in pids):
        status = 1
        break
    if time.monotonic() > deadline:
        print("[run_scenario] still missing after %g s: %s" % (timeout, " ".join(missing)), flush=True)
        status = 3
        break
    rclpy.spin_once(node, timeout_sec=0.1)
node.destroy_node()
rclpy.try_shutdown()
sys.exit(status)
'

USAGE="usage: scripts/run_scenario.sh --trajectory NAME --scheme NAME --out DIR
                              [--realtime-factor F [--realtime-priority P]]
                              [--params-file EXTRA.yaml ...] [--namespace NS]
                              [--fault-grace S] [--live-view]
  --trajectory NAME      sparse | dense | polyline | circle | figure_eight (config/trajectory.yaml)
  --scheme NAME          the automaton config/supervisor_NAME.yaml: 1 the paper's hybrid automaton,
                         2 Controller 1 only, or another (python -m wmr_supervisor.schemes names)
  --out DIR              run directory: a new or empty directory
  --realtime-factor F    0 (default): lockstep; F > 0: the plant paces itself at F x wall time
  --realtime-priority P  real time only: run the control loop (plant, trajectory generator,
                         controllers, supervisor) under SCHED_FIFO priority P (1-98) and the
                         listeners (recorder, monitor, live view) at P + 1 (chrt; needs root,
                         CAP_SYS_NICE or an rtprio limit of P + 1)
  --params-file FILE     an extra ROS 2 parameter file given to every node (repeatable)
  --namespace NS         run the whole graph in namespace /NS (-r __ns:=/NS for every node), so
                         several robots can share one ROS domain
  --fault-grace S        after a node other than the plant stops mid-run, wait up to S s (default
                         $FAULT_GRACE) for the monitor's verdict before stopping the graph; 0: at once
  --live-view            also start the live view (scripts/run_live_view.sh): the graph in Foxglove
                         on ws://127.0.0.1:8765 (config/live_view.yaml), stopped with the graph"

say() { echo "[run_scenario] $*"; }
usage_error() { echo "[run_scenario] error: $*" >&2; echo "$USAGE" >&2; exit 2; }

# --- arguments -------------------------------------------------------------------------------------
trajectory='' scheme='' out='' rtf='' rt_priority='' namespace='' extras=() live_view=0
need_value() { [ "$2" -ge 2 ] || usage_error "$1 needs a value"; }
while [ $# -gt 0 ]; do
  case "$1" in
    --trajectory) need_value "$1" $#; trajectory="$2"; shift 2 ;;
    --trajectory=*) trajectory="${1#*=}"; shift ;;
    --scheme) need_value "$1" $#; scheme="$2"; shift 2 ;;
    --scheme=*) scheme="${1#*=}"; shift ;;
    --out) need_value "$1" $#; out="$2"; shift 2 ;;
    --out=*) out="${1#*=}"; shift ;;
    --realtime-factor) need_value "$1" $#; rtf="$2"; shift 2 ;;
    --realtime-factor=*) rtf="${1#*=}"; shift ;;
    --realtime-priority) need_value "$1" $#; rt_priority="$2"; shift 2 ;;
    --realtime-priority=*) rt_priority="${1#*=}"; shift ;;
    --params-file) need_value "$1" $#; extras+=("$2"); shift 2 ;;
    --params-file=*) extras+=("${1#*=}"); shift ;;
    --namespace) need_value "$1" $#; namespace="$2"; shift 2 ;;
    --namespace=*) namespace="${1#*=}"; shift ;;
    --fault-grace) need_value "$1" $#; FAULT_GRACE="$2"; shift 2 ;;
    --fault-grace=*) FAULT_GRACE="${1#*=}"; shift ;;
    --live-view) live_view=1; shift ;;
    -h|--help) echo "$USAGE"; exit 0 ;;
    *) usage_error "unknown argument '$1'" ;;
  esac
done
[ -n "$trajectory" ] || usage_error "--trajectory is required"
[ -n "$scheme" ] || usage_error "--scheme is required"
[ -n "$out" ] || usage_error "--out is required"
if [ -n "$rtf" ]; then
  [[ "$rtf" =~ ^[0-9]+([.][0-9]+)?$ ]] || usage_error "--realtime-factor must be a number >= 0 (got '$rtf')"
  awk -v f="$rtf" 'BEGIN { exit !(f <= 100) }' || usage_error "--realtime-factor must be <= 100 (got '$rtf')"
  [[ "$rtf" == *.* ]] || rtf="$rtf.0"  # a double for the parameter
fi
if [ -n "$rt_priority" ]; then
  [[ "$rt_priority" =~ ^[0-9]+$ ]] && [ "$rt_priority" -ge 1 ] && [ "$rt_priority" -le 98 ] \
    || usage_error "--realtime-priority must be a whole number from 1 to 98 (got '$rt_priority')"
  awk -v f="${rtf:-0}" 'BEGIN { exit !(f > 0) }' \
    || usage_error "--realtime-priority needs --realtime-factor F > 0 (in lockstep no step has a deadline)"
  command -v chrt >/dev/null 2>&1 \
    || { echo "[run_scenario] error: --realtime-priority needs chrt (util-linux), which is not installed" >&2; exit 2; }
  chrt -f "$(( rt_priority + 1 ))" true 2>/dev/null \
    || { echo "[run_scenario] error: --realtime-priority $rt_priority: SCHED_FIFO priority $(( rt_priority + 1 )) is not permitted here (run as root, give CAP_SYS_NICE, or raise the rtprio limit: ulimit -r)" >&2; exit 2; }
fi
namespace="${namespace#/}"; namespace="${namespace%/}"
if [ -n "$namespace" ] && ! [[ "$namespace" =~ ^[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*$ ]]; then
  usage_error "--namespace must be a ROS namespace such as robot1 or fleet/robot1 (got '$namespace')"
fi
[[ "$FAULT_GRACE" =~ ^[0-9]+$ ]] || usage_error "--fault-grace must be a whole number of seconds (got '$FAULT_GRACE')"
params_abs=()
for file in "${extras[@]+"${extras[@]}"}"; do
  [ -f "$file" ] && [ -r "$file" ] || usage_error "--params-file '$file' is not a readable file"
  params_abs+=("$(cd "$(dirname "$file")" && pwd)/$(basename "$file")")
done
if [ -e "$out" ] && { [ ! -d "$out" ] || [ -n "$(ls -A "$out" 2>/dev/null)" ]; }; then
  usage_error "--out '$out' exists and is not an empty directory"
fi

if [ "${WMR_ROOT:-}" != "$ROOT" ] || ! command -v ros2 >/dev/null 2>&1; then
  set +u
  # shellcheck disable=SC1091
  source "$SCRIPTS/env.sh"
  set -u
fi
names="$(python -c 'from wmr_trajectory.trajectories import TRAJECTORY_NAMES; print(" ".join(TRAJECTORY_NAMES))')" \
  || { echo "[run_scenario] error: cannot import wmr_trajectory (run scripts/setup.sh)" >&2; exit 2; }
case " $names " in
  *" $trajectory "*) ;;
  *) usage_error "--trajectory must be one of: $names (got '$trajectory')" ;;
esac
# The controller nodes of the scheme's modes, as the supervisor will read its automaton.
controller_files=()
for file in "${params_abs[@]+"${params_abs[@]}"}"; do controller_files+=(--params-file "$file"); done
listed="$(python -m wmr_supervisor.schemes controllers "$scheme" --config "$ROOT/config" \
  "${controller_files[@]+"${controller_files[@]}"}" 2>&1)" || usage_error "--scheme: ${listed#schemes: error: }"
CONTROLLERS=()
while IFS= read -r name; do
  [ -n "$name" ] || continue
  case "$name" in
    plant|trajectory_generator|supervisor|recorder|scenario_monitor)
      usage_error "scheme $scheme: a mode's controller is named $name, like another node of the graph" ;;
  esac
  [[ "$name" =~ ^[A-Za-z_][A-Za-z0-9_]*$ ]] \
    || usage_error "scheme $scheme: a mode's controller '$name' is not a node name"
  CONTROLLERS+=("$name")
done <<< "$listed"
# A section of a --params-file that applies to no node of this graph (a misspelt node name) would be
# ignored by rcl: refuse it.
checked="$(python -m wmr_analysis.scenario check --scheme "$scheme" --namespace "/$namespace" \
  --config "$ROOT/config" "${controller_files[@]+"${controller_files[@]}"}" 2>&1)" \
  || { echo "[run_scenario] error: ${checked#scenario: error: }" >&2; exit 2; }

# --- the run directory -----------------------------------------------------------------------------
mkdir -p "$out/logs" || { echo "[run_scenario] error: cannot create '$out'" >&2; exit 2; }
OUT="$(cd "$out" && pwd)"
LOGS="$OUT/logs"
on_terminal=0
[ -t 1 ] && on_terminal=1
{
  echo "# Written by scripts/run_scenario.sh: the overrides of this run (given to every node after"
  echo "# the configuration files and any --params-file)."
  echo "# scenario: trajectory=$trajectory scheme=$scheme realtime_factor=${rtf:-0.0}"
  echo "/**/trajectory_generator:"
  echo "  ros__parameters:"
  echo "    trajectory: $trajectory"
  echo "/**/recorder:"   # a section, not -p recorder:output:=, which rcl applies in no namespace
  echo "  ros__parameters:"
  echo "    output: '${OUT//\'/\'\'}/bag'"
  if [ "$on_terminal" = 1 ]; then  # the monitor's progress: one line, rewritten in place
    echo "/**/scenario_monitor:"
    echo "  ros__parameters:"
    echo "    progress_style: line"
  fi
  if [ -n "$rtf" ]; then
    echo "/**/plant:"
    echo "  ros__parameters:"
    echo "    realtime_factor: $rtf"
  fi
} > "$OUT/scenario.yaml"
PARAMS=()
for file in "${params_abs[@]+"${params_abs[@]}"}"; do PARAMS+=(--params-file "$file"); done
PARAMS+=(--params-file "$OUT/scenario.yaml")
NS_PREFIX=''
if [ -n "$namespace" ]; then
  NS_PREFIX="/$namespace"
  PARAMS+=(-r "__ns:=$NS_PREFIX")
fi

# --- processes -------------------------------------------------------------------------------------
# Job control: every node gets its own process group, so a Ctrl-C reaches this script alone, which
# then stops the nodes in order (and background jobs do not start with SIGINT ignored).
set -m
declare -A PID=() STATUS=() KILLED=()
STARTED=()          # node names in start order
STOPPING=0
STOP_WALL=?

# With --realtime-priority P the control loop runs under SCHED_FIFO P and the listeners at P + 1:
# they take little CPU a step and only listen, and above the loop they never fall behind (a reader
# whose history is full holds up its writers), so a loop that needs more CPU than the machine has
# misses deadlines instead of starving the recorder (docs/architecture.md, "Time").
scheduling() {  # scheduling NAME: the chrt prefix of node NAME, if any
  [ -n "$rt_priority" ] || return 0
  case "$1" in
    recorder|scenario_monitor|live_view) echo chrt -f "$(( rt_priority + 1 ))" ;;
    *) echo chrt -f "$rt_priority" ;;
  esac
}

start() {  # start NAME SCRIPT [ARGS...]: SCRIPT ARGS PARAMS, output to logs/NAME.log
  local name="$1" script="$2"; shift 2
  local prefix=()
  read -r -a prefix <<< "$(scheduling "$name")"
  if [ "$name" = scenario_monitor ]; then
    "${prefix[@]+"${prefix[@]}"}" bash "$SCRIPTS/$script" "$@" "${PARAMS[@]}" \
      > >(trap '' INT TERM; exec tee "$LOGS/$name.log") 2>&1 &
  else
    "${prefix[@]+"${prefix[@]}"}" bash "$SCRIPTS/$script" "$@" "${PARAMS[@]}" > "$LOGS/$name.log" 2>&1 &
  fi
  PID[$name]=$!
  STARTED+=("$name")
}

running() { [ -n "${PID[$1]:-}" ] && [ -z "${STATUS[$1]:-}" ] && kill -0 "${PID[$1]}" 2>/dev/null; }

collect() {  # collect NAME: wait for its exit status (once)
  local name="$1"
  if [ -z "${STATUS[$name]:-}" ]; then
    wait "${PID[$name]}" 2>/dev/null
    STATUS[$name]=$?
  fi
}

# A node is stopped with SIGTERM, which it treats as it treats SIGINT (node_support.StopRequest); a
# process still importing its modules (stopped because another node refused its parameters) ends on
# it at once and silently, where SIGINT would print a KeyboardInterrupt traceback.
stop_group() {  # stop_group TIMEOUT NAME...: SIGTERM to each, wait up to TIMEOUT s, then SIGKILL
  local name deadline timeout="$1"
  shift
  for name in "$@"; do running "$name" && kill -TERM "${PID[$name]}" 2>/dev/null; done
  deadline=$(( $(date +%s%N) + timeout * 1000000000 ))
  for name in "$@"; do
    [ -n "${PID[$name]:-}" ] || continue
    while running "$name" && [ "$(date +%s%N)" -lt "$deadline" ]; do sleep 0.1; done
    if running "$name"; then
      kill -KILL "${PID[$name]}" 2>/dev/null
      KILLED[$name]=$timeout
      echo "[run_scenario] $name did not exit within ${timeout} s of SIGTERM: killed" >&2
    fi
    collect "$name"
  done
}

stop_all() {  # the plant first (no new steps), the supervisor (before the controllers whose services
              # it watches: a controller gone first is a fault to it), the others, the recorder last
  [ "$STOPPING" = 1 ] && return
  STOPPING=1
  [ -n "${grace_pid:-}" ] && kill "$grace_pid" 2>/dev/null  # the timer of --fault-grace
  local name others=() stop_start
  stop_start=$(date +%s%N)
  [ -n "${PID[plant]:-}" ] && stop_group "$STOP_TIMEOUT" plant
  [ -n "${PID[supervisor]:-}" ] && stop_group "$STOP_TIMEOUT" supervisor
  for name in "${STARTED[@]+"${STARTED[@]}"}"; do
    case "$name" in plant|supervisor|recorder) ;; *) others+=("$name") ;; esac
  done
  [ ${#others[@]} -gt 0 ] && stop_group "$STOP_TIMEOUT" "${others[@]}"
  [ -n "${PID[recorder]:-}" ] && stop_group "$RECORDER_STOP_TIMEOUT" recorder
  wait 2>/dev/null  # the monitor's tee
  STOP_WALL="$(awk -v ns="$(( $(date +%s%N) - stop_start ))" 'BEGIN { printf "%.1f", ns / 1e9 }')"
}

status_line() {
  local name line=""
  for name in "${STARTED[@]+"${STARTED[@]}"}"; do line+=" $name=${STATUS[$name]:-?}"; done
  say "exit status:$line"
}

on_signal() {
  trap '' INT TERM
  echo "[run_scenario] interrupted: stopping every node" >&2
  stop_all
  status_line
  exit "$1"
}
trap 'on_signal 130' INT
trap 'on_signal 143' TERM
trap 'stop_all' EXIT

signal_name() {  # signal_name STATUS: " (killed by SIGKILL)" for a status above 128, else nothing
  [ "$1" -gt 128 ] 2>/dev/null && [ "$1" -lt 160 ] && echo " (killed by SIG$(kill -l "$(( $1 - 128 ))"))"
}

refusal() {  # the one-line message of a node that refused its parameters, or its last line
  grep -m1 -E '^\[[^]]*\] error: ' "$LOGS/$1.log" 2>/dev/null || tail -n 1 "$LOGS/$1.log" 2>/dev/null
}

say "$trajectory, scheme $scheme, ${rtf:+realtime factor $rtf, }${rt_priority:+SCHED_FIFO $rt_priority (listeners $(( rt_priority + 1 ))), }${namespace:+namespace /$namespace, }run directory $OUT"
wall_start=$(date +%s%N)

use_recorder=0 no_recorder=''
executables="$(ros2 pkg executables wmr_bag 2>&1)"
if ! grep -qx 'wmr_bag recorder' <<< "$executables"; then
  no_recorder="'ros2 pkg executables wmr_bag' does not list recorder"
elif ! module_check="$(python -c 'import importlib.util, sys; sys.exit(importlib.util.find_spec("wmr_bag.recorder_node") is None)' 2>&1)"; then
  no_recorder="its module wmr_bag.recorder_node is not installed${module_check:+: $module_check}"
fi
if [ -z "$no_recorder" ]; then
  use_recorder=1
  start recorder run_recorder.sh  # its output: DIR/scenario.yaml, after config/recorder.yaml
  deadline=$(( $(date +%s%N) + RECORDER_READY * 1000000000 ))
  until grep -q 'recording ' "$LOGS/recorder.log" 2>/dev/null; do
    if ! running recorder || [ "$(date +%s%N)" -ge "$deadline" ]; then break; fi
    sleep 0.1
  done
else
  say "the run is not recorded: $no_recorder"
fi
if [ "$live_view" = 1 ] && { [ "$use_recorder" = 0 ] || running recorder; }; then
  start live_view run_live_view.sh  # a viewer only: nothing of the run waits for it
  deadline=$(( $(date +%s%N) + RECORDER_READY * 1000000000 ))
  until grep -q 'serving .* on ws://' "$LOGS/live_view.log" 2>/dev/null; do
    if ! running live_view || [ "$(date +%s%N)" -ge "$deadline" ]; then break; fi
    sleep 0.1
  done
  url="$(grep -o -m1 'ws://[^ ]*' "$LOGS/live_view.log" 2>/dev/null)"
  [ -n "$url" ] && say "live view: connect Foxglove to $url (layout: docs/foxglove/wmr_layout.json)"
fi
if { [ "$use_recorder" = 0 ] || running recorder; } && { [ "$live_view" = 0 ] || running live_view; }; then
  start plant run_plant.sh
  start trajectory_generator run_trajectory_generator.sh
  for name in "${CONTROLLERS[@]+"${CONTROLLERS[@]}"}"; do start "$name" run_controller.sh "$name"; done
  start scenario_monitor run_scenario_monitor.sh
  # The supervisor calls the enable and hold services from its first step: start it once they
  # are on the graph (or a node has stopped, or GRAPH_READY s have passed: it then reports it).
  live=()
  for name in "${STARTED[@]}"; do live+=("${PID[$name]}"); done
  services=("$NS_PREFIX/trajectory_generator/hold")
  for name in "${CONTROLLERS[@]+"${CONTROLLERS[@]}"}"; do services+=("$NS_PREFIX/$name/enable"); done
  python -c "$WAIT_FOR_SERVICES" "$GRAPH_READY" "${live[*]}" "${services[@]}"
  # 0: all there; 3: not within GRAPH_READY s (the supervisor then reports what is missing);
  # otherwise a node has stopped, which the wait below reports.
  case $? in 0|3) start supervisor run_supervisor.sh --scheme "$scheme" ;; esac
fi

# --- wait for the monitor's verdict, or the first node that stops ---------------------------------
# A node other than the plant that stops once the run is under way (the monitor has seen a step)
# does not end it at once: the graph's own fault handling (the plant's command timeouts, the
# supervisor's fault mode, which the monitor reports) gets up to FAULT_GRACE s to reach the
# monitor's verdict, and is recorded meanwhile. Before that, or for the plant, the run ends at once.
first_exit='' grace_pid=''
while :; do
  pids=()
  for name in "${STARTED[@]}"; do [ -z "${STATUS[$name]:-}" ] && pids+=("${PID[$name]}"); done
  [ ${#pids[@]} -gt 0 ] || break
  done_pid=''
  wait -n -p done_pid "${pids[@]}" ${grace_pid:+"$grace_pid"}
  status=$?
  [ -n "$done_pid" ] || continue
  if [ "$done_pid" = "$grace_pid" ]; then
    grace_pid=''
    say "no verdict within ${FAULT_GRACE} s of $first_exit stopping: stopping the graph" >&2
    break
  fi
  exited=''
  for name in "${STARTED[@]}"; do
    if [ "${PID[$name]}" = "$done_pid" ]; then STATUS[$name]=$status; exited=$name; fi
  done
  [ -n "$first_exit" ] || first_exit=$exited
  case "$exited" in scenario_monitor|plant) break ;; esac
  [ -n "$grace_pid" ] && continue  # already waiting for the verdict
  if [ "$FAULT_GRACE" != 0 ] && grep -q '^\[monitor\] running:' "$LOGS/scenario_monitor.log" 2>/dev/null; then
    echo "[run_scenario] $exited stopped during the run (status $status$(signal_name "$status")):" \
      "waiting up to ${FAULT_GRACE} s for the monitor's verdict" >&2
    sleep "$FAULT_GRACE" &
    grace_pid=$!
    continue
  fi
  break
done
[ -n "$grace_pid" ] && { kill "$grace_pid" 2>/dev/null; wait "$grace_pid" 2>/dev/null; }
wall_ns=$(( $(date +%s%N) - wall_start ))
stop_all
trap - EXIT

# --- report ----------------------------------------------------------------------------------------
started_run=0
grep -q '^\[monitor\] running:' "$LOGS/scenario_monitor.log" 2>/dev/null && started_run=1
complete=0
[ "${STATUS[scenario_monitor]:-}" = 0 ] && grep -q '^\[monitor\] complete at' "$LOGS/scenario_monitor.log" && complete=1

monitor_meaning() {
  case "$1" in
    0) echo "complete" ;; 1) echo "the supervisor reported a fault" ;;
    2) echo "refused its parameters" ;; 3) echo "P_c did not settle at the goal in time" ;;
    4) echo "no verdict within the monitor's wall_timeout" ;; 5) echo "stopped before a verdict" ;;
    *) echo "status $1" ;;
  esac
}

failed=0 refused=0 slow=()
for name in "${STARTED[@]}"; do
  if [ "${STATUS[$name]}" = 2 ] && [ -z "${KILLED[$name]:-}" ]; then
    echo "[run_scenario] $name refused its parameters: $(refusal "$name")" >&2
    refused=1
  fi
done
if [ -n "$first_exit" ] && [ "$first_exit" != scenario_monitor ]; then
  failed=1
  [ "$refused" = 1 ] || echo "[run_scenario] $first_exit stopped before the end of the run (status ${STATUS[$first_exit]}$(signal_name "${STATUS[$first_exit]}"))" >&2
fi
if [ "$refused" = 0 ]; then  # after a refusal, the others' statuses are its consequence
  for name in "${STARTED[@]}"; do
    st="${STATUS[$name]}"
    if [ -n "${KILLED[$name]:-}" ] && [ "$complete" = 1 ] && [ "$name" != recorder ]; then
      # The verdict is the monitor's, on what was recorded; a node slow to stop after it does not
      # change it (the recorder does: its bag would not be closed).
      slow+=("$name")
    elif [ -n "${KILLED[$name]:-}" ]; then
      echo "[run_scenario] $name: killed (SIGKILL) after ${KILLED[$name]} s; last lines of logs/$name.log:" >&2
      tail -n 15 "$LOGS/$name.log" | sed 's/^/    /' >&2
      failed=1
    elif [ "$name" = scenario_monitor ] && [ "$st" != 0 ]; then
      echo "[run_scenario] scenario_monitor: $(monitor_meaning "$st") (status $st); last lines of logs/$name.log:" >&2
      tail -n 5 "$LOGS/$name.log" | sed 's/^/    /' >&2
      failed=1
    elif [ "$st" != 0 ]; then
      echo "[run_scenario] $name exited with status $st; last lines of logs/$name.log:" >&2
      tail -n 15 "$LOGS/$name.log" | sed 's/^/    /' >&2
      failed=1
    fi
  done
fi
if [ "$started_run" = 0 ] && [ -e "$OUT/bag" ]; then
  rm -rf "$OUT/bag"
  say "the run never started: removed $OUT/bag"
fi
status_line
wall="$(awk -v ns="$wall_ns" 'BEGIN { printf "%.1f", ns / 1e9 }')"
if [ "$complete" = 1 ] && [ "$failed" = 0 ] && [ "$refused" = 0 ]; then
  where="logs in $LOGS"
  [ "$use_recorder" = 1 ] && where+=", bag $OUT/bag"
  say "complete in $wall s of wall time (the graph stopped in ${STOP_WALL} s); $where"
  for name in "${slow[@]+"${slow[@]}"}"; do
    say "note: $name was slow to stop after the run had completed (killed after ${KILLED[$name]} s of SIGTERM); the verdict and the bag stand"
  done
  exit 0
fi
if [ "$refused" = 1 ]; then
  say "failed: a node refused its parameters (wall $wall s); logs in $LOGS"
  exit 3
fi
say "failed after $wall s of wall time; logs in $LOGS"
exit 1

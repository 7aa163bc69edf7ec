# shellcheck shell=bash
# What every scripts/run_<node>.sh shares. Sourced, not run:
#   source "$(dirname "${BASH_SOURCE[0]}")/lib/run_node.sh"
#   run_node NODE [SCHEME] -- "$@"
# run_node execs
#   ros2 run PKG EXECUTABLE --ros-args --params-file FILE ... ARGS...
# with the package, the executable and the parameter files the bring-up gives node NODE in a graph
# of scheme SCHEME (default 1), from wmr_bringup.spec (python -m wmr_bringup.single): the shared
# files first, so the node's own section overrides a shared value (rcl applies sections in the
# order in which they first appear; docs/nodes.md, "Overriding"). A node name that is not one of
# the graph's is a controller. A plain `-p name:=value` joins the shared `/**` section: to
# override a value of the node's own file use `-p <node>:name:=value` or a further
# `--params-file` (later files win).
#
# script_help ARGS... (scripts/lib/usage.sh): with -h or --help among ARGS, prints the calling
#   script's usage and exits 0.
# node_env: sources scripts/env.sh unless this workspace's environment is active already.
WMR_SCRIPTS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
WMR_CONFIG="$(cd "$WMR_SCRIPTS/../config" && pwd)"

# shellcheck disable=SC1091
source "$WMR_SCRIPTS/lib/usage.sh"

node_env() {
  if [ "${WMR_ROOT:-}" != "$(dirname "$WMR_SCRIPTS")" ] || ! command -v ros2 >/dev/null 2>&1; then
    local nounset=0
    [[ $- == *u* ]] && nounset=1 && set +u
    # shellcheck disable=SC1091
    source "$WMR_SCRIPTS/env.sh"
    [ "$nounset" = 1 ] && set -u
  fi
  return 0
}

run_node() {  # run_node NODE [SCHEME] -- ARGS...
  local node="$1" scheme=1 lines
  shift
  if [ $# -gt 0 ] && [ "$1" != -- ]; then scheme="$1"; shift; fi
  [ $# -gt 0 ] && shift  # the --
  script_help "$@"
  node_env
  # the node's package, executable and parameter files: wmr_bringup.spec, as the bring-up gives them
  lines="$(python -m wmr_bringup.single "$node" --scheme "$scheme" --config "$WMR_CONFIG" 2>&1)" || {
    echo "$(basename "$0"): $lines" >&2
    exit 2
  }
  local -a found files=()
  mapfile -t found <<< "$lines"
  local file
  for file in "${found[@]:2}"; do files+=(--params-file "$file"); done
  # Until the node's own code runs, SIGINT is ignored (and inherited so through the exec): the
  # environment scripts (colcon's) and Python's start-up (the ROS wheels' .pth hook) would stop on
  # a Ctrl-C with a KeyboardInterrupt traceback, and after colcon's the script went on. From its
  # first line the node ends on SIGINT silently, until it is up and stops on it
  # (wmr_common.entry); a Ctrl-C in the first fraction of a second is lost.
  trap '' INT
  exec ros2 run "${found[0]}" "${found[1]}" --ros-args "${files[@]}" "$@"
}

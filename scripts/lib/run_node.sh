# shellcheck shell=bash
# What every scripts/run_<node>.sh shares. Sourced, not run:
#   source "$(dirname "${BASH_SOURCE[0]}")/lib/run_node.sh"
#   run_node PKG EXECUTABLE [OWN_FILE...] -- "$@"
# run_node execs
#   ros2 run PKG EXECUTABLE --ros-args --params-file config/robot.yaml --params-file config/scenario.yaml \
#            [--params-file OWN_FILE ...] ARGS...
# (an OWN_FILE without a leading / is in config/). The shared files come first, so the node's own
# section overrides a shared value: rcl applies sections in the order in which they first appear
# (docs/nodes.md, "Overriding"). A plain `-p name:=value` joins the shared `/**` section: to
# override a value of the node's own file use `-p <node>:name:=value` or a further
# `--params-file` (later files win).
#
# script_help ARGS... (scripts/lib/usage.sh): with -h or --help among ARGS, prints the calling
#   script's usage and exits 0.
# node_env: sources scripts/env.sh unless this workspace's environment is active already.
WMR_SCRIPTS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
WMR_CONFIG="$(cd "$WMR_SCRIPTS/../config" && pwd)"
WMR_SHARED_FILES=(robot.yaml scenario.yaml)  # = wmr_supervisor.schemes.SHARED_FILES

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

run_node() {  # run_node PKG EXECUTABLE [OWN_FILE...] -- ARGS...
  local package="$1" executable="$2" file files=()
  shift 2
  for file in "${WMR_SHARED_FILES[@]}"; do files+=(--params-file "$WMR_CONFIG/$file"); done
  while [ $# -gt 0 ] && [ "$1" != -- ]; do
    case "$1" in /*) file="$1" ;; *) file="$WMR_CONFIG/$1" ;; esac
    files+=(--params-file "$file")
    shift
  done
  [ $# -gt 0 ] && shift  # the --
  script_help "$@"
  # Until the node's own code runs, SIGINT is ignored (and inherited so through the exec): the
  # environment scripts (colcon's) and Python's start-up (the ROS wheels' .pth hook) would stop on
  # a Ctrl-C with a KeyboardInterrupt traceback, and after colcon's the script went on. From its
  # first line the node ends on SIGINT silently, until it is up and stops on it
  # (wmr_common.entry); a Ctrl-C in the first fraction of a second is lost.
  trap '' INT
  node_env
  exec ros2 run "$package" "$executable" --ros-args "${files[@]}" "$@"
}

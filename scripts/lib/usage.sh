# shellcheck shell=bash
# script_help ARGS...: with -h or --help among ARGS, prints the usage of the calling script (its
# header comment: the lines after `#!` up to the first line that is not a comment) and exits 0.
# Sourced by every script before it does any work:
#   source "$(dirname "${BASH_SOURCE[0]}")/lib/usage.sh"; script_help "$@"
script_help() {
  local arg
  for arg in "$@"; do
    case "$arg" in
      -h|--help)
        sed -n '2,${/^#/!q;s/^# \{0,1\}//;p}' "$0"
        exit 0 ;;
    esac
  done
}

# The option loop of the study scripts (scripts/bound.sh, scripts/robustness.sh), sourced by them.
#
#   study_args SCRIPT "FLAG ..." "OPTION ..." "$@"
#
# --study and --out set STUDY and OUT; a FLAG (no value) is appended to the array FLAGS, an OPTION
# with its value to the array PASS; anything else, or an option without its value, is refused in one
# line on stderr with exit status 2, before any work.
fail() { echo "error: $*" >&2; exit 2; }
study_args() {
  local script="$1" flags=" $2 " options=" --study --out $3 "
  shift 3
  FLAGS=()
  PASS=()
  while [ $# -gt 0 ]; do
    if [[ "$flags" == *" $1 "* ]]; then
      FLAGS+=("$1")
      shift
    elif [[ "$options" == *" $1 "* ]]; then
      [ $# -ge 2 ] || fail "$1: needs a value (see the head of scripts/$script)"
      case "$1" in
        --study) STUDY="$2" ;;
        --out) OUT="$2" ;;
        *) PASS+=("$1" "$2") ;;
      esac
      shift 2
    else
      local allowed
      allowed="$(echo $flags $options | sed "s/ /, /g")"
      fail "$1: unknown option (allowed: $allowed)"
    fi
  done
}

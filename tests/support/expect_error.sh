# Sourced by the CLI test scripts. `fail MESSAGE` counts a failure; `expect_error NAME NEEDLE CMD...`
# runs CMD and checks the error policy: exit != 0, exactly one line on stderr, containing NEEDLE
# (the file or flag it must name). Returns non-zero (after counting) when a check failed.
failures=0
fail() { echo "FAIL $*"; failures=$((failures + 1)); }
expect_error() {
  local name=$1 needle=$2
  shift 2
  "$@" > "$name.stdout" 2> "$name.stderr"
  local rc=$? msg
  msg=$(cat "$name.stderr")
  if [ $rc -eq 0 ]; then fail "$name: exit 0"; return 1; fi
  if [ "$(wc -l < "$name.stderr")" -ne 1 ]; then fail "$name: not one line on stderr: $msg"; return 1; fi
  if ! grep -qF -- "$needle" "$name.stderr"; then fail "$name: '$needle' not in: $msg"; return 1; fi
  echo "ok   $name (exit $rc): $msg"
}

# Helpers for the program tests (sourced). Each test records failures and ends with finish.
failures=0
out=$(mktemp); err=$(mktemp)
work=$(mktemp -d)
trap 'rm -rf "$out" "$err" "$work"' EXIT
fail() { echo "FAIL: $*" >&2; failures=$((failures + 1)); }
# expect_exit CODE NAME CMD...: runs CMD (stdout -> $out, stderr -> $err), checks its exit code.
expect_exit() {
  local want=$1 name=$2; shift 2
  timeout 60 "$@" >"$out" 2>"$err"; local got=$?
  if [ "$got" -ne "$want" ]; then
    fail "$name: exit $got, expected $want"; sed 's/^/  stdout: /' "$out" >&2; sed 's/^/  stderr: /' "$err" >&2
  fi
}
expect_nonzero() {
  local name=$1; shift
  timeout 60 "$@" >"$out" 2>"$err"; local got=$?
  [ "$got" -ne 0 ] || fail "$name: exit 0, expected a failure"
}
# expect_line FILE REGEX NAME: some line of FILE matches the extended regex.
expect_line() { grep -Eq -- "$2" "$1" || { fail "$3: no line matches /$2/"; sed 's/^/  | /' "$1" >&2; }; }
finish() {
  if [ "$failures" -ne 0 ]; then echo "$failures failure(s)" >&2; exit 1; fi
  echo "ok"
}

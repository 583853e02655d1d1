#!/usr/bin/env bash
# Both programs: --help, --version, and bad usage exit codes.
# Usage: cli_basics.sh BIN_DIR SOURCE_DIR
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"

for p in seamtrackd seamtrack; do
  expect_exit 0 "$p --help" "$bin/$p" --help
  grep -q "Usage" "$out" || fail "$p --help prints no usage"
  expect_exit 0 "$p --version" "$bin/$p" --version
  grep -Eq "^$p [0-9]+\.[0-9]+\.[0-9]+" "$out" || fail "$p --version: '$(cat "$out")'"
done
expect_exit 0 "seamtrack version" "$bin/seamtrack" version
expect_nonzero "seamtrack with no subcommand" "$bin/seamtrack"
expect_nonzero "seamtrack unknown subcommand" "$bin/seamtrack" frobnicate
expect_exit 2 "seamtrackd without --config" "$bin/seamtrackd"
grep -q -- "--config FILE is required" "$err" || fail "seamtrackd without --config: '$(cat "$err")'"
finish

#!/usr/bin/env bash
# seamtrackd --check-config (and seamtrack check-config): exit codes and the error format.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"

# Every example config is valid, with a one-line summary.
for f in "$src"/config/*.yaml; do
  expect_exit 0 "check-config $(basename "$f")" "$bin/seamtrackd" --check-config "$f"
  [ "$(wc -l < "$out")" -eq 1 ] || fail "check-config $(basename "$f"): summary is not one line"
  expect_exit 0 "seamtrack check-config $(basename "$f")" "$bin/seamtrack" check-config "$f"
done

# Missing or unreadable file: exit 1.
expect_exit 1 "missing file" "$bin/seamtrackd" --check-config /nonexistent/cell.yaml
grep -q "/nonexistent/cell.yaml" "$err" || fail "missing file: the message does not name the file"
mkdir -p "$work/dir.yaml"
expect_exit 1 "a directory" "$bin/seamtrackd" --check-config "$work/dir.yaml"

# A file with several errors of different kinds: exit 2, every error as file:line: key: message.
cfg="$src/config/sim-cell.yaml"
sed -e 's/^\(\s*frame_rate_hz:\).*/\1 -5/' \
    -e 's/^\(\s*backend:\) sim$/\1 simulator/' \
    -e 's/^\(\s*max_deviation_mm:\).*/\1 .nan/' "$cfg" > "$work/broken.yaml"
printf 'bogus_section:\n  x: 1\n' >> "$work/broken.yaml"
expect_exit 2 "broken config" "$bin/seamtrackd" --check-config "$work/broken.yaml"
b="$work/broken.yaml"
expect_line "$err" "^$b:[0-9]+: camera\.frame_rate_hz: .*out of range.*\(expected" "out of range"
expect_line "$err" "^$b:[0-9]+: camera\.backend: unknown camera backend 'simulator'" "unknown backend"
expect_line "$err" "^$b:[0-9]+: safety\.max_deviation_mm: .*(finite|NaN|nan)" "non-finite"
expect_line "$err" "^$b:[0-9]+: bogus_section: unknown key" "unknown key"
[ "$(grep -c "^$b:" "$err")" -ge 4 ] || fail "not all errors reported at once"

# Wrong type and missing key.
sed -e 's/^\(\s*width_px:\) 1536$/\1 wide/' "$cfg" > "$work/type.yaml"
expect_exit 2 "wrong type" "$bin/seamtrackd" --check-config "$work/type.yaml"
expect_line "$err" "^$work/type.yaml:[0-9]+: camera\.width_px: .*expected" "wrong type"
grep -v "^\s*name:" "$cfg" > "$work/missing.yaml"
expect_exit 2 "missing key" "$bin/seamtrackd" --check-config "$work/missing.yaml"
expect_line "$err" "^$work/missing.yaml:[0-9]+: cell\.name: .*missing" "missing key"

# YAML syntax error: exit 2 with its line.
printf 'cell:\n  name: [unclosed\n' > "$work/syntax.yaml"
expect_exit 2 "syntax error" "$bin/seamtrackd" --check-config "$work/syntax.yaml"
expect_line "$err" "^$work/syntax.yaml:[0-9]+: " "syntax error line"
finish

#!/usr/bin/env bash
# `cmake --install` of the (already built) build tree into a staging root (DESTDIR, so no
# real install and nothing outside $work): the two programs, the systemd unit configured for
# the install prefix, the sysusers file, the example configs, scenarios and docs; nothing
# else (no libraries, tests or benchmarks); the installed daemon validates the installed
# example configs; `systemd-analyze verify` accepts the unit when it can run here.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
build=$(dirname "$bin")

# expect_file KIND PATH NAME: PATH exists as KIND (-f file, -x executable, -d directory).
expect_file() { test "$1" "$2" || fail "$3: ${2#"$work"/} missing (test $1)"; }

# Installed as the .deb lays it out: prefix /usr, the config directory /etc/seamtrack.
root="$work/root"
expect_exit 0 "cmake --install --prefix /usr" env DESTDIR="$root" cmake --install "$build" --prefix /usr
expect_file -x "$root/usr/sbin/seamtrackd" "daemon"
expect_file -x "$root/usr/bin/seamtrack" "CLI"
unit="$root/usr/lib/systemd/system/seamtrackd@.service"
expect_file -f "$unit" "unit"
if [ -f "$unit" ]; then
  expect_line "$unit" '^ExecStart=/usr/sbin/seamtrackd --config /etc/seamtrack/%i\.yaml$' "ExecStart in the prefix"
  expect_line "$unit" '^Type=notify$' "Type=notify"
  expect_line "$unit" '^WatchdogSec=[0-9]+' "WatchdogSec"
  expect_line "$unit" '^User=seamtrack$' "User"
  expect_line "$unit" '^RuntimeDirectory=seamtrack$' "RuntimeDirectory"
  ! grep -q '@[A-Z_]*@' "$unit" || fail "unit: an unreplaced @VARIABLE@"
fi
expect_file -f "$root/usr/lib/sysusers.d/seamtrack.conf" "sysusers file"
expect_file -d "$root/etc/seamtrack" "config directory"
[ -z "$(ls -A "$root/etc/seamtrack" 2>/dev/null)" ] || fail "/etc/seamtrack is not empty (no config is installed there)"
ex="$root/usr/share/seamtrack/examples"
for f in "$src"/config/*.yaml "$src"/config/scenarios/*.yaml; do
  expect_file -f "$ex/${f#"$src"/config/}" "example $(basename "$f")"
done
expect_file -f "$root/usr/share/doc/seamtrack/README.md" "README"
for f in "$src"/docs/*.md; do
  expect_file -f "$root/usr/share/doc/seamtrack/$(basename "$f")" "doc $(basename "$f")"
done
# Only the two programs: no static libraries, headers, tests or benchmarks.
extra=$(cd "$root" && find . \( -type f -o -type l \) \
          ! -path ./usr/sbin/seamtrackd ! -path ./usr/bin/seamtrack \
          ! -path ./usr/lib/systemd/system/seamtrackd@.service ! -path ./usr/lib/sysusers.d/seamtrack.conf \
          ! -path './usr/share/seamtrack/examples/*' ! -path './usr/share/doc/seamtrack/*' | sort)
[ -z "$extra" ] || fail "installed files outside the expected layout: $extra"

# The installed daemon checks the installed example configs.
for f in "$ex"/*.yaml; do
  expect_exit 0 "installed seamtrackd --check-config $(basename "$f")" "$root/usr/sbin/seamtrackd" --check-config "$f"
done

# Another prefix: the unit's ExecStart follows it (it is configured at install time).
expect_exit 0 "cmake --install --prefix /opt/seamtrack" env DESTDIR="$work/opt" cmake --install "$build" --prefix /opt/seamtrack
unit2="$work/opt/opt/seamtrack/lib/systemd/system/seamtrackd@.service"
expect_file -f "$unit2" "unit under /opt/seamtrack"
[ -f "$unit2" ] && expect_line "$unit2" '^ExecStart=/opt/seamtrack/sbin/seamtrackd --config ' "ExecStart under /opt/seamtrack"
expect_file -x "$work/opt/opt/seamtrack/sbin/seamtrackd" "daemon under /opt/seamtrack"

# systemd-analyze verify on an instance of the unit, with ExecStart pointing at the staged
# daemon (the unit names /usr/sbin/seamtrackd, not installed on this machine). What counts
# is what it says about the unit file itself ("FILE:LINE: Unknown key ...", "FILE:LINE:
# Failed to parse ..."): systemd only warns about those and exits 0, so its exit code
# alone does not tell. Skipped where systemd-analyze is absent; other complaints (it cannot
# run fully in some containers) are shown as a note.
if ! command -v systemd-analyze >/dev/null 2>&1; then
  echo "note: systemd-analyze not found; the unit is not verified" >&2
else
  v="$work/verify"
  mkdir -p "$v"
  sed "s|^ExecStart=/usr/sbin/seamtrackd |ExecStart=$root/usr/sbin/seamtrackd |" "$unit" > "$v/seamtrackd@.service"
  ln -s "seamtrackd@.service" "$v/seamtrackd@test-cell.service"
  timeout 60 systemd-analyze verify "$v/seamtrackd@test-cell.service" >"$out" 2>"$err"; rc=$?
  if grep -Eq "^$v/seamtrackd@[^:]*\.service:[0-9]+:" "$err"; then
    fail "systemd-analyze verify: the unit file has errors"; sed 's/^/  | /' "$err" >&2
  elif [ "$rc" -ne 0 ] || [ -s "$err" ]; then
    echo "note: systemd-analyze verify (exit $rc) said nothing about the unit file, but:" >&2
    sed 's/^/  | /' "$err" >&2
  fi
fi
finish

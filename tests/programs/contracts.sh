#!/usr/bin/env bash
# The shared contract checker (../shared/tools/check-contracts), when it is there, on the
# main build in build/. Skipped (passes) for other build trees.
set -u
bin=$1; src=$2
checker="$src/../shared/tools/check-contracts"
if [ ! -x "$checker" ]; then echo "no $checker: skipped"; exit 0; fi
if [ "$(cd "$bin/../.." && pwd)" != "$(cd "$src" && pwd)" ] || [ "$(basename "$(dirname "$bin")")" != "build" ]; then
  echo "not the main build: skipped"; exit 0
fi
cd "$src" && timeout 600 "$checker"

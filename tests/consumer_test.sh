#!/usr/bin/env bash
# The installed package as a user gets it: `cmake --install` into a fresh prefix, a clean build of
# tests/consumer against it (find_package(slampost CONFIG)), and its kept count checked against
# the installed CLI's on the same cloud. Usage: consumer_test.sh BUILD_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
build=$1 src=$2 work=$3
rm -rf "$work"
mkdir -p "$work"
cmake --install "$build" --prefix "$work/prefix" >"$work/install.log"
test -f "$work/prefix/lib/cmake/slampost/slampostConfig.cmake"
test -f "$work/prefix/lib/cmake/slampost/slampostConfigVersion.cmake"
test -x "$work/prefix/bin/slampost"
# The licences travel with it: slampost's and Qhull's notice (DESIGN.md).
test -f "$work/prefix/share/doc/slampost/LICENSE"
grep -qi "qhull" "$work/prefix/share/doc/slampost/qhull-copyright.txt"
cmake -S "$src/tests/consumer" -B "$work/build" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$work/prefix" >"$work/configure.log"
cmake --build "$work/build" >"$work/build.log"
"$work/prefix/bin/slampost" generate "$work/cloud.ply" --shape sphere --points 20000 --noise 0.01 \
  --outliers 0.05 --seed 3 >/dev/null 2>&1
got=$("$work/build/consumer" "$work/cloud.ply")
want=$("$work/prefix/bin/slampost" filter statistical "$work/cloud.ply" "$work/kept.ply" --json \
  | python3 -c 'import json,sys; print(json.load(sys.stdin)["kept"])')
echo "consumer kept $got, CLI kept $want"
[ "$got" = "$want" ] && [ "$got" -gt 0 ] && [ "$got" -lt 21000 ]

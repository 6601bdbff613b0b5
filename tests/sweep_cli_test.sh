#!/usr/bin/env bash
# CLI tests of `slampost sweep` on a small file dataset (registered in ctest):
# The sweep is a 3-slot chain (filter or none, a second radius filter or none, an upsampler or
# none) over two file datasets.
#   resume SLAMPOST WORKDIR      a --stop-after crash plus a torn line, and a real kill -9
#                                halfway, each then --resume: the same final table as an
#                                uninterrupted run
#   mpi SLAMPOST WORKDIR MPIRUN  mpirun -np 2 gives the same final table as one process
# Tables are compared without their last three columns (seconds per stage).
set -euo pipefail
mode=$1 S=$2 work=$3
rm -rf "$work"
mkdir -p "$work"
cd "$work"
"$S" generate map.ply --shape planes --points 1500 --noise 0.01 --outliers 0.06 --seed 3 -q
"$S" generate map2.ply --shape sphere --points 1000 --noise 0.01 --outliers 0.05 --seed 5 -q
"$S" generate ref.ply --shape planes --points 12000 --noise 0 --outliers 0 --seed 4 -q
"$S" generate ref2.ply --shape sphere --points 8000 --noise 0 --outliers 0 --seed 6 -q
cat > sweep.yaml <<'YAML'
datasets:
  - {map: map.ply, reference: ref.ply}
  - {map: map2.ply, reference: ref2.ply}
chain:
  - one-of:
      - none
      - statistical: {k: [8, 20], std: {from: 0.5, to: 3.0, step: 0.5}}
      - radius: {radius: [3x, 5x], min_neighbors: [1, 3]}
  - one-of: [none, {radius: {radius: 4x, min_neighbors: 2}}]
  - one-of:
      - none
      - voxel-grid-dilation: {search_radius: 6x, voxel_size: [1x, 1.5x], iterations: 1}
      - random-uniform-density: {search_radius: 4x, density: 20}
      - sample-local-plane: {search_radius: 4x, upsampling_radius: 1.2x, step: 0.6x}
evaluate: {tau: [0.02, 0.05]}
YAML
strip() { awk -F, -v OFS=, '{NF -= 3; print}' "$1"; }
same() {
  if ! cmp -s <(strip "$1") <(strip "$2"); then
    echo "FAIL: $1 and $2 differ:"; diff <(strip "$1") <(strip "$2") | head -20; exit 1
  fi
  echo "ok: $2 equals $1 ($(($(wc -l < "$1") - 1)) rows)"
}
# A config error is reported with file:line:column before any work (exit 2, nothing written).
printf 'datasets:\n  - {map: map.ply}\nchain:\n  - voxel-grid-dilation: {iterations: [1, lots]}\n' > bad.yaml
set +e
"$S" sweep bad.yaml --out bad 2> bad.txt
rc=$?
set -e
grep -q "bad.yaml:4:43: chain\[1\].voxel-grid-dilation.iterations: expected a number, got 'lots'" bad.txt &&
  [ "$rc" = 2 ] && [ ! -e bad ] || { echo "FAIL: config error: rc $rc, $(cat bad.txt)"; exit 1; }
"$S" sweep sweep.yaml --out full --threads 1 -q
total=$(($(wc -l < full/results.csv) - 1))
[ "$total" = $((2 * 17 * 2 * 5)) ] || { echo "FAIL: $total rows"; exit 1; }

if [ "$mode" = resume ]; then
  # 1. A simulated crash (exit 3 right after logging 40 rows, no final outputs), then a torn line.
  set +e
  "$S" sweep sweep.yaml --out crash1 --threads 1 -q --stop-after 40
  rc=$?
  set -e
  [ "$rc" = 3 ] || { echo "FAIL: --stop-after exited with $rc"; exit 1; }
  [ ! -e crash1/results.csv ] || { echo "FAIL: results.csv after a crash"; exit 1; }
  printf '{"combination": 9, "id": "trunc' >> crash1/rows.jsonl
  "$S" sweep sweep.yaml --out crash1 --resume --threads 1 -q
  same full/results.csv crash1/results.csv
  # Without --resume an existing log is refused (exit 2), and --resume of a finished sweep
  # computes nothing and gives the same table.
  set +e
  "$S" sweep sweep.yaml --out crash1 --threads 1 -q 2> err.txt
  rc=$?
  set -e
  [ "$rc" = 2 ] && grep -q "use --resume" err.txt || { echo "FAIL: existing log not refused"; exit 1; }
  "$S" sweep sweep.yaml --out crash1 --resume --threads 1 -q --json > again.json
  grep -q '"computed": 0' again.json || { echo "FAIL: a finished sweep recomputed rows"; exit 1; }
  same full/results.csv crash1/results.csv

  # 2. A real kill -9 once about a third of the rows are logged.
  "$S" sweep sweep.yaml --out crash2 --threads 1 -q &
  pid=$!
  for _ in $(seq 1 6000); do
    n=0
    [ -f crash2/rows.jsonl ] && n=$(($(wc -l < crash2/rows.jsonl) - 1))
    [ "$n" -ge $((total / 3)) ] && break
    sleep 0.01
  done
  kill -9 "$pid"
  wait "$pid" 2>/dev/null || true
  logged=$(($(wc -l < crash2/rows.jsonl) - 1))
  echo "killed with $logged of $total rows logged"
  [ ! -e crash2/results.csv ] || { echo "FAIL: the sweep finished before kill -9"; exit 1; }
  [ "$logged" -lt "$total" ] || { echo "FAIL: every row was logged before kill -9"; exit 1; }
  "$S" sweep sweep.yaml --out crash2 --resume --threads 1 -q --json > resumed.json
  grep -q "\"resumed\": $logged" resumed.json || { echo "FAIL: resume did not keep $logged rows"; exit 1; }
  same full/results.csv crash2/results.csv
elif [ "$mode" = mpi ]; then
  # By name from PATH: OpenMPI takes an absolute /bin/mpirun as --prefix / and refuses it.
  PATH="$(dirname "$4"):$PATH"
  MPIRUN=$(basename "$4")
  "$MPIRUN" --oversubscribe --allow-run-as-root -np 2 "$S" sweep sweep.yaml --out mpi --threads 1 -q --json > mpi.json
  grep -q '"processes": 2' mpi.json || { echo "FAIL: not 2 processes"; cat mpi.json; exit 1; }
  same full/results.csv mpi/results.csv
  # Resuming a distributed sweep: crash after 60 rows, then mpirun --resume.
  set +e
  "$S" sweep sweep.yaml --out mpi2 --threads 1 -q --stop-after 50
  set -e
  "$MPIRUN" --oversubscribe --allow-run-as-root -np 2 "$S" sweep sweep.yaml --out mpi2 --resume --threads 1 -q
  same full/results.csv mpi2/results.csv
else
  echo "usage: $0 resume|mpi SLAMPOST WORKDIR [MPIRUN]"; exit 2
fi
echo "all ok"

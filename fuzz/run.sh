#!/usr/bin/env bash
# Run every fuzz target (or those named) for N seconds each on one core,
# seeded with the test fixtures, the real data and a few files masque
# writes, and print the executions and findings of each.
#
#   bash fuzz/run.sh 600              # every target, 10 minutes each
#   bash fuzz/run.sh 60 stl ply       # two targets, a minute each
#
# Needs the nightly toolchain and cargo-fuzz (cargo install cargo-fuzz).
# A crash or a hang leaves its input in fuzz/artifacts/<target>/: make it a
# fixture and a regression test in tests/, and fix it. Seeds larger than
# -max_len (64 KiB) are truncated by libFuzzer: the small phantom's files and
# tests/data are the useful ones.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(stl obj ply off vtk vtu vtp landmarks markups plan problem tet_solve)
fi
realdata=../shared/realdata
seed() {  # seed <target> <files...>: copy the files that exist into its corpus
  local t=$1; shift
  mkdir -p "fuzz/corpus/$t"
  for f in "$@"; do
    [ -f "$f" ] && cp "$f" "fuzz/corpus/$t/" || true
  done
}
seeds_made=fuzz/corpus/.seeded
if [ ! -f "$seeds_made" ]; then
  tmp=$(mktemp -d)
  cargo build --release -q
  ./target/release/masque phantom --subjects 1 --level 2 --out "$tmp/db" > /dev/null
  ./target/release/masque convert "$tmp/db/S00/skull.stl" "$tmp/s.ply" > /dev/null 2>&1 || true
  ./target/release/masque convert "$tmp/db/S00/skull.stl" "$tmp/s.obj" > /dev/null 2>&1 || true
  ./target/release/masque convert "$tmp/db/S00/skull.stl" "$tmp/s.off" > /dev/null 2>&1 || true
  seed stl "$tmp/db/S00/skull.stl" $realdata/*.stl
  seed obj "$tmp/s.obj"
  seed ply "$tmp/s.ply"
  seed off "$tmp/s.off"
  seed vtk tests/data/*.vtk
  seed vtu tests/data/*.vtu "$tmp/db/S00/mask.vtu"
  seed vtp tests/data/*.vtp "$tmp/db/S00/face.vtp"
  seed landmarks "$tmp/db/S00/landmarks.csv"
  seed plan plans/*.toml
  seed problem
  printf '[materials.default]\nE = 1.0\nnu = 0.3\n[[dirichlet]]\nselect = { half_space = { point = [0, 0, 0], normal = [0, 0, -1] } }\n' \
    > fuzz/corpus/problem/bar.toml
  mkdir -p fuzz/corpus/tet_solve
  rm -rf "$tmp"
  touch "$seeds_made"
fi
# (seeded every run: a corpus made before the target existed has none)
seed markups tests/data/landmarks/*.json tests/data/landmarks/*.fcsv tests/data/landmarks/*.pp
printf '%-10s %12s %10s %s\n' target executions seconds findings
for t in "${targets[@]}"; do
  log=fuzz/artifacts/$t.log
  mkdir -p "fuzz/artifacts/$t"
  touch "$log.start"   # findings counted: the files newer than this
  set +e
  cargo +nightly fuzz run "$t" "fuzz/corpus/$t" -- -max_total_time="$secs" -max_len=65536 \
    -print_final_stats=1 -timeout=1 -rss_limit_mb=2048 -malloc_limit_mb=64 \
    -artifact_prefix="fuzz/artifacts/$t/" > "$log" 2>&1
  rc=$?
  set -e
  execs=$( (grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1) || true)
  took=$( (grep -o 'Done [0-9]* runs in [0-9]* second' "$log" | grep -o '[0-9]* second' | grep -o '[0-9]*' | tail -1) || true)
  found=$(find "fuzz/artifacts/$t" -type f -newer "$log.start" | wc -l)
  reach=$( (grep -o 'tet_solve reached: .*' "$log" | tail -1 | sed 's/tet_solve reached: /; /') || true)
  printf '%-10s %12s %10s %s\n' "$t" "${execs:-?}" "${took:-?}" "$found (rc $rc)$reach"
  # The targets' scratch folders (masque_fuzz::with_file), of processes no longer alive.
  for dir in /dev/shm/masque-fuzz-* "${TMPDIR:-/tmp}"/masque-fuzz-*; do
    [ -d "$dir" ] && [ -O "$dir" ] || continue
    kill -0 "${dir##*-}" 2> /dev/null || rm -rf "$dir" || true
  done
done

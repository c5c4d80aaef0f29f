#!/usr/bin/env bash
# Installs the built tree into a scratch prefix, builds tests/package against
# it with find_package(meshloc), and runs the consumer.
set -euo pipefail
build_dir=$1
source_dir=$2
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
cmake --install "$build_dir" --prefix "$scratch/prefix" >/dev/null
cmake -S "$source_dir/tests/package" -B "$scratch/consumer" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$scratch/prefix" >/dev/null
cmake --build "$scratch/consumer" >/dev/null
"$scratch/consumer/consumer" "$scratch/triangle.ply"
test -x "$scratch/prefix/bin/ml-convert"
echo "package check: ok"

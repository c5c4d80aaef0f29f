#!/usr/bin/env bash
# Manual benchmark (not part of `make test` or `make bench`): per-vertex AO by
# ml-ao against MeshLab's "Ambient Occlusion" filter on the same mesh, one
# core each (both pinned to CPU 0), in the same run. Prints both CPU times
# (user + sys of the process, including reading the mesh and writing the
# result; wall time is distorted when the machine is shared), the ratio, and
# Pearson's r between MeshLab's per-vertex quality and our `ao` scalar.
#
# Needs the `meshlab` and `xvfb` Debian packages (an anchor for this
# measurement only, not a meshloc dependency) and GNU time (/usr/bin/time).
#
#   bash bench/ao_vs_meshlab.sh build/bin/ml-ao build/testdata/dragon/dragon_vrip.ply [views] [run...]
#
# MeshLab runs once with `views` (default 128) directions; ml-ao runs once for
# each `run`, written RAYS[:SMOOTH[:BUILD_QUALITY]] (--rays, --smooth,
# --build_quality; default: the MeshLab view count with ml-ao's defaults).
set -euo pipefail
ml_ao=${1:?path to ml-ao}
mesh=${2:?input mesh (.ply)}
rays=${3:-128}
shift $(( $# < 3 ? $# : 3 ))
runs=("$@")
[ ${#runs[@]} -gt 0 ] || runs=("$rays")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

cat > "$work/ao.mlx" <<MLX
<!DOCTYPE FilterScript>
<FilterScript>
 <filter name="Ambient Occlusion">
  <Param type="RichEnum" value="0" name="occMode" enum_val0="per-Vertex" enum_val1="per-Face (deprecated)" enum_cardinality="2"/>
  <Param type="RichFloat" value="0" name="dirBias"/>
  <Param type="RichInt" value="${rays}" name="reqViews"/>
  <Param type="RichPoint3f" x="0" y="1" z="0" name="coneDir"/>
  <Param type="RichFloat" value="30" name="coneAngle"/>
  <Param type="RichBool" value="false" name="useGPU"/>
  <Param type="RichInt" value="512" name="depthTexSize"/>
 </filter>
</FilterScript>
MLX

compare() {
  python3 - "$work/meshlab.ply" "$work/ours.ply" "$work/meshlab.time" "$work/ours.time" <<'PY'
import math, struct, sys

TYPES = {"char": "b", "int8": "b", "uchar": "B", "uint8": "B", "short": "h", "int16": "h",
         "ushort": "H", "uint16": "H", "int": "i", "int32": "i", "uint": "I", "uint32": "I",
         "float": "f", "float32": "f", "double": "d", "float64": "d"}

def vertex_property(path, wanted):
    """Values of one scalar vertex property (vertex element first, no lists in it)."""
    with open(path, "rb") as f:
        fmt, count, props = None, 0, []
        in_vertex = False
        while True:
            line = f.readline().decode("ascii", "replace").strip()
            if line.startswith("format"):
                fmt = line.split()[1]
            elif line.startswith("element"):
                in_vertex = line.split()[1] == "vertex"
                if in_vertex:
                    count = int(line.split()[2])
            elif line.startswith("property") and in_vertex:
                parts = line.split()
                props.append((parts[-1], parts[1]))
            elif line == "end_header":
                break
        names = [p[0] for p in props]
        for name in wanted:
            if name in names:
                index = names.index(name)
                break
        else:
            raise SystemExit(f"{path}: no vertex property among {wanted} (has {names})")
        if fmt == "ascii":
            return [float(f.readline().split()[index]) for _ in range(count)]
        endian = "<" if fmt == "binary_little_endian" else ">"
        record = struct.Struct(endian + "".join(TYPES[t] for _, t in props))
        data = f.read(record.size * count)
        return [v[index] for v in record.iter_unpack(data)]

meshlab = vertex_property(sys.argv[1], ["quality", "scalar_quality"])
ours = vertex_property(sys.argv[2], ["ao"])
n = len(ours)
mx, my = sum(meshlab) / n, sum(ours) / n
sxy = sum((a - mx) * (b - my) for a, b in zip(meshlab, ours))
sxx = sum((a - mx) ** 2 for a in meshlab)
syy = sum((b - my) ** 2 for b in ours)
r = sxy / math.sqrt(sxx * syy)
def cpu_and_wall(path):
    user, system, wall = map(float, open(path).read().split()[-3:])
    return user + system, wall

meshlab_cpu, meshlab_wall = cpu_and_wall(sys.argv[3])
ours_cpu, ours_wall = cpu_and_wall(sys.argv[4])
print(f"vertices {n}")
print(f"meshlab  {meshlab_cpu:8.2f} s CPU ({meshlab_wall:.2f} s wall)")
print(f"ml-ao    {ours_cpu:8.2f} s CPU ({ours_wall:.2f} s wall)")
print(f"speed-up {meshlab_cpu / ours_cpu:8.2f}x (CPU)")
print(f"pearson r {r:.4f}")
PY
}

echo "load: $(uptime)"
taskset -c 0 xvfb-run -a /usr/bin/time -f "%U %S %e" -o "$work/meshlab.time" \
  meshlabserver -i "$mesh" -o "$work/meshlab.ply" -m vq -s "$work/ao.mlx" > "$work/meshlab.log" 2>&1 \
  || { cat "$work/meshlab.log"; exit 1; }
for run in "${runs[@]}"; do
  IFS=: read -r n smooth quality <<< "$run"
  flags=(--rays "$n")
  [ -z "${smooth:-}" ] || flags+=(--smooth "$smooth")
  [ -z "${quality:-}" ] || flags+=(--build_quality "$quality")
  taskset -c 0 /usr/bin/time -f "%U %S %e" -o "$work/ours.time" \
    "$ml_ao" --quiet --threads 1 "${flags[@]}" --input "$mesh" --output "$work/ours.ply"
  echo "== ml-ao ${flags[*]} vs MeshLab reqViews=$rays (load: $(cut -d' ' -f1-3 /proc/loadavg))"
  compare
done

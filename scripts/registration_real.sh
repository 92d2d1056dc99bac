#!/usr/bin/env bash
# Real-mesh rows of docs/registration.md: the built-in model's mean mandible, maxilla and face
# registered to the ArtiSynth jaw.obj / maxilla.obj (mm, Z-up: (x, y, z) -> (x, z, -y)) and to
# the ICT-FaceKit neutral (cm: --target-scale 10; the 51 inner iBUG landmarks, ICT's
# idx_to_landmark_verts 17..67, against the model's ibug_17..ibug_67). Writes OUT/*.ply,
# OUT/*.json reports, OUT/*.png heat maps, and prints the residual table.
#
#   scripts/registration_real.sh [BUILD_DIR (build/release)] [OUT (build/release/registration_real)]
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build/release}
out=${2:-$build/registration_real}
data=../shared/data
bin="$build/bin/sculptor"
[[ -x $bin ]] || { echo "registration_real.sh: $bin not built" >&2; exit 1; }
for f in "$data/skull/artisynth/dynjaw/jaw.obj" "$data/skull/artisynth/dynjaw/maxilla.obj" \
         "$data/ict-facekit/generic_neutral_mesh.obj" "$data/ict-facekit/vertex_indices.json"; do
  [[ -f $f ]] || { echo "registration_real.sh: $f absent; skipped" >&2; exit 77; }
done
mkdir -p "$out"
python3 - "$data" "$out" <<'PY'
import json, sys
data, out = sys.argv[1], sys.argv[2]
for name in ("jaw", "maxilla"):
    with open(f"{data}/skull/artisynth/dynjaw/{name}.obj") as src, open(f"{out}/{name}_yup.obj", "w") as dst:
        for line in src:
            t = line.split()
            if t and t[0] in ("v", "vn"):
                x, y, z = map(float, t[1:4])
                line = f"{t[0]} {x:.7f} {z:.7f} {-y:.7f}\n"
            dst.write(line)
V = [list(map(float, l.split()[1:4])) for l in open(f"{data}/ict-facekit/generic_neutral_mesh.obj") if l.startswith("v ")]
ids = json.load(open(f"{data}/ict-facekit/vertex_indices.json"))["idx_to_landmark_verts"]
with open(f"{out}/ict_landmarks.csv", "w") as f:
    f.write("name,x,y,z\n")
    for k in range(17, 68):
        x, y, z = V[ids[k]]
        f.write(f"ibug_{k:02d},{x},{y},{z}\n")
PY
"$bin" register --template builtin --target "$out/jaw_yup.obj" --part mandible --allow-nonmanifold \
    -o "$out/jaw.ply" --report "$out/jaw.json"
"$bin" register --template builtin --target "$out/maxilla_yup.obj" --part maxilla --allow-nonmanifold \
    -o "$out/maxilla.ply" --report "$out/maxilla.json"
"$bin" register --template builtin --target "$data/ict-facekit/generic_neutral_mesh.obj" --part face \
    --target-scale 10 --landmarks-target "$out/ict_landmarks.csv" -o "$out/ict_face.ply" \
    --report "$out/ict_face.json"
for n in jaw maxilla ict_face; do
  "$bin" render "$out/$n.ply" -o "$out/$n.png" --view side --heatmap distance_mm --range 0,3 \
      --label "distance to scan (mm)"
done
"$bin" render "$out/ict_face.ply" -o "$out/ict_face_front.png" --view front --heatmap distance_mm \
    --range 0,3 --label "distance to scan (mm)"
python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
print("| scan | template / scan vertices | mean mm | median | p95 | max | landmark mm | flipped | degenerate | folds repaired | time s |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
for n, label in (("jaw", "ArtiSynth jaw.obj"), ("maxilla", "ArtiSynth maxilla.obj"), ("ict_face", "ICT neutral (inner iBUG)")):
    j = json.load(open(f"{out}/{n}.json"))
    s = j["surface_distance"]
    lm = f'{j["landmark_error"]["mean_mm"]:.3f}' if "landmark_error" in j else "–"
    rep = sum(st.get("folds_repaired", 0) for st in j["stages"])
    print(f'| {label} | {j["template_vertices"]} / {j["target_vertices"]} | {s["mean_mm"]:.3f} | {s["median_mm"]:.3f} | '
          f'{s["p95_mm"]:.2f} | {s["max_mm"]:.1f} | {lm} | {j["flipped_triangles"]} | {j["degenerate_triangles"]} | {rep} | {j["seconds"]:.0f} |')
PY

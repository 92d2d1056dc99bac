#!/usr/bin/env bash
# Real-mesh rows of docs/registration.md: the built-in model's mean mandible, maxilla and face
# registered to the ArtiSynth dynjaw jaw.obj / maxilla.obj (mm, Z-up; also the jaw turned Y-up,
# (x, y, z) -> (x, z, -y)), the Badin and UBC jaws and maxillae (m) and the ICT-FaceKit neutral
# (cm; with the 51 inner iBUG landmarks, ICT's idx_to_landmark_verts 17..67, against the
# model's ibug_17..ibug_67, and without landmarks). Writes OUT/*.ply,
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
# As a user would: no flags. The scans' defects are repaired and their units (ICT: cm, Badin
# and UBC: m) read from their size, with a warning; without landmarks the template is placed by
# centroids / principal axes + ICP (the ArtiSynth bones as they are, Z-up).
reg() {  # name part target [more options]
  local name=$1 part=$2 target=$3; shift 3
  "$bin" register --template builtin --target "$target" --part "$part" -o "$out/$name.ply" \
      --report "$out/$name.json" "$@"
}
art=$data/skull/artisynth
reg jaw mandible "$art/dynjaw/jaw.obj"
reg maxilla maxilla "$art/dynjaw/maxilla.obj"
reg jaw_yup mandible "$out/jaw_yup.obj"
reg badin_jaw mandible "$art/badin/badinjaw.obj"
reg badin_maxilla maxilla "$art/badin/badinmaxilla.obj"
reg ubc_jaw mandible "$art/badin/ubcjaw.obj"
reg ubc_maxilla maxilla "$art/badin/ubcmaxilla.obj"
reg ict_face face "$data/ict-facekit/generic_neutral_mesh.obj" --landmarks-target "$out/ict_landmarks.csv"
reg ict_face_nolm face "$data/ict-facekit/generic_neutral_mesh.obj"
for n in jaw maxilla badin_jaw ubc_maxilla ict_face; do
  "$bin" render "$out/$n.ply" -o "$out/$n.png" --view side --heatmap distance_mm --range 0,3 \
      --label "distance to scan (mm)"
done
"$bin" render "$out/ict_face.ply" -o "$out/ict_face_front.png" --view front --heatmap distance_mm \
    --range 0,3 --label "distance to scan (mm)"
python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
rows = (("jaw", "ArtiSynth jaw.obj (Z-up, as is)"), ("jaw_yup", "ArtiSynth jaw.obj turned Y-up"),
        ("maxilla", "ArtiSynth maxilla.obj (Z-up)"), ("badin_jaw", "Badin jaw (m)"), ("badin_maxilla", "Badin maxilla (m)"),
        ("ubc_jaw", "UBC jaw (m)"), ("ubc_maxilla", "UBC maxilla (m)"), ("ict_face", "ICT neutral (cm; inner iBUG)"),
        ("ict_face_nolm", "ICT neutral (cm; no landmarks)"))
print("| scan | repaired | units x | placement | template / scan vertices | mean mm | median | p95 | max | landmark mm | flipped | degenerate | time s |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for n, label in rows:
    j = json.load(open(f"{out}/{n}.json"))
    s = j["surface_distance"]
    lm = f'{j["landmark_error"]["mean_mm"]:.3f}' if "landmark_error" in j else "–"
    pl = j["placement"]["chosen"] if "placement" in j else "landmarks"
    print(f'| {label} | {j["scan_repair"]["summary"]} | {j["scan_unit_scale"]:g} | {pl} | {j["template_vertices"]} / {j["target_vertices"]} | '
          f'{s["mean_mm"]:.3f} | {s["median_mm"]:.3f} | {s["p95_mm"]:.2f} | {s["max_mm"]:.1f} | {lm} | {j["flipped_triangles"]} | '
          f'{j["degenerate_triangles"]} | {j["seconds"]:.0f} |')
PY

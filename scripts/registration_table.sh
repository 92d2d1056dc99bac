#!/usr/bin/env bash
# The virtual-LUCY accuracy table of docs/registration.md: SUBJECTS subjects (seeds 100..) x
# pre/post, coarse resolution, re-meshed targets; rigid ICP, NICP (Amberg 2007), the paper's
# stages ("paper") and the refined stages ("ours"), all against the mean-subject template.
# Runs two bench processes (one thread each) and writes the table between the
# <!-- lucy-table:begin --> / <!-- lucy-table:end --> markers of docs/registration.md.
#
#   scripts/registration_table.sh [SUBJECTS (20)] [BUILD_DIR (build/release)] [CSV_OUT]
#   METHODS=prioronly,prior scripts/registration_table.sh 20   # only those rows: they replace
#       or join the rows already in the table, the others stay (say in the doc which run made which)
#   PARTS=face METHODS=prior scripts/registration_table.sh 20  # one part's rows
# The shape-prior rows ("prior", "prioronly") learn their PCA from seeds 1000..1099 (pre/post),
# disjoint from the test seeds 100..
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-20}
build=${2:-build/release}
csv=${3:-$build/registration_lucy_runs.csv}
bench="$build/bin/bench_registration"
[[ -x $bench ]] || { echo "registration_table.sh: $bench not built (cmake --build $build --target bench_registration)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
methods=${METHODS:-rigid,nicp,paper,ours}
parts=${PARTS:-mandible,maxilla,face}
h=$(( (n + 1) / 2 ))
start=$(date +%s)
OMP_NUM_THREADS=1 "$bench" --table "$h" --first-seed 100 --methods "$methods" --parts "$parts" --csv "$tmp/a.csv" 2> "$tmp/a.log" &
pa=$!
if (( n - h > 0 )); then
  OMP_NUM_THREADS=1 "$bench" --table $(( n - h )) --first-seed $(( 100 + h )) --methods "$methods" --parts "$parts" --csv "$tmp/b.csv" 2> "$tmp/b.log" &
  pb=$!
  wait "$pb"
fi
wait "$pa"
cat "$tmp"/*.csv > "$csv"
echo "registration_table.sh: $(wc -l < "$csv") runs in $(( $(date +%s) - start )) s -> $csv" >&2
python3 - "$csv" docs/registration.md "$n" <<'PY'
import csv, sys, collections
rows = list(csv.reader(open(sys.argv[1])))
names = {"rigid": "rigid ICP", "nicp": "NICP (Amberg 2007)", "paper": "paper stages (ED / Laplacian)",
         "ours": "refined stages (ours)", "prioronly": "shape-prior fit alone",
         "prior": "**shape prior + stages (ours)**"}
order = ["rigid", "nicp", "paper", "ours", "prioronly", "prior"]
goal = {"mandible": 0.5, "maxilla": 0.5, "face": 0.8}
header = ["| part | method | runs | corr. error mm (mean / worst) | runs ≤ goal | surface dist. mm (mean / worst) | landmark error mm | flipped | degenerate | time s |",
          "|---|---|---|---|---|---|---|---|---|---|"]
doc = open(sys.argv[2]).read()
b, e = "<!-- lucy-table:begin -->", "<!-- lucy-table:end -->"
# Rows already in the table, keyed by (part, method), kept unless this run re-made them.
old = {}
if b in doc and e in doc:
    for line in doc[doc.index(b) + len(b):doc.index(e)].strip().splitlines()[2:]:
        cells = [x.strip() for x in line.strip("|").split("|")]
        key = [k for k, v in names.items() if v == cells[1] or v.strip("*") == cells[1].strip("*")]
        if key: old[(cells[0], key[0])] = line
new = {}
for part in ("mandible", "maxilla", "face"):
    for m in order:
        sel = [r for r in rows if r[0] == part and r[1] == m]
        if sel: new[(part, m)] = sel
out = list(header)
for part in ("mandible", "maxilla", "face"):
  for m in order:
    if (part, m) not in new:
        if (part, m) in old: out.append(old[(part, m)])
        continue
    sel = new[(part, m)]
    c = [float(r[4]) for r in sel]; s = [float(r[5]) for r in sel]; l = [float(r[6]) for r in sel]
    f = sum(int(r[7]) for r in sel); d = sum(int(r[8]) for r in sel); t = [float(r[9]) for r in sel]
    ok = sum(1 for x in c if x <= goal[part])
    out.append(f"| {part} | {names[m]} | {len(sel)} | {sum(c)/len(c):.3f} / {max(c):.3f} | {ok} (≤ {goal[part]}) | "
               f"{sum(s)/len(s):.3f} / {max(s):.3f} | {sum(l)/len(l):.3f} | {f} | {d} | {sum(t)/len(t):.2f} |")
table = "\n".join(out)
if b in doc and e in doc:
    doc = doc[:doc.index(b) + len(b)] + "\n" + table + "\n" + doc[doc.index(e):]
    open(sys.argv[2], "w").write(doc)
print(table)
PY

#!/usr/bin/env bash
# Reproduces the virtual-LUCY table of docs/ct-validation.md: N subjects x pre/post at full
# resolution (about 40 s per volume on 2 cores), written between the table markers of the doc.
# Usage: scripts/ct_validation.sh [subjects=10] [first_seed=100]   (after building ct_validation)
set -euo pipefail
cd "$(dirname "$0")/.."
bin=build/release/bin/ct_validation
[[ -x $bin ]] || { echo "build it first: cmake --build build/release --target ct_validation" >&2; exit 1; }
table=$(mktemp)
"$bin" "${1:-10}" "${2:-100}" | tee "$table"
doc=docs/ct-validation.md
python3 - "$doc" "$table" <<'PY'
import sys
doc, table = sys.argv[1], open(sys.argv[2]).read().strip()
s = open(doc).read()
a, b = "<!-- lucy-table:begin -->", "<!-- lucy-table:end -->"
i, j = s.index(a) + len(a), s.index(b)
open(doc, "w").write(s[:i] + "\n" + table + "\n" + s[j:])
PY
rm -f "$table"
echo "ct_validation: table written to $doc"

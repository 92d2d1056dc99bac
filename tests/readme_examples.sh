#!/usr/bin/env bash
# Runs every ```bash and ```python block of README.md in order (from the repository root), so
# that the README cannot go stale. Blocks that run the test suite itself (ctest) are skipped.
# Python blocks run with Debian's /usr/bin/python3 (python3-numpy), with the build tree's Python
# module (build/release/python) on PYTHONPATH.
set -euo pipefail
cd "$(dirname "$0")/.."
blocks=$(mktemp -d)
trap 'rm -rf "$blocks"' EXIT
awk -v dir="$blocks" '
  /^```bash[[:space:]]*$/ { n++; inside = 1; file = sprintf("%s/%03d.sh", dir, n); next }
  /^```python[[:space:]]*$/ { n++; inside = 1; file = sprintf("%s/%03d.py", dir, n); next }
  /^```/ { inside = 0; next }
  inside { print > file }
' README.md
# The README's C++ example is examples/cpp/main.cpp, verbatim (the bash block below builds that).
awk '/^```cpp[[:space:]]*$/ { inside = 1; next } /^```/ { inside = 0; next } inside { print }' README.md > "$blocks/cpp.txt"
if ! diff -u examples/cpp/main.cpp "$blocks/cpp.txt"; then
  echo "readme: the C++ block differs from examples/cpp/main.cpp" >&2
  exit 1
fi
rm "$blocks/cpp.txt"
count=0
for block in "$blocks"/*; do
  if grep -q 'ctest' "$block"; then
    echo "readme: skipping $(basename "$block") (runs the tests)"
    continue
  fi
  echo "readme: running block $(basename "$block"):"
  sed 's/^/    /' "$block"
  case "$block" in
    *.py) PYTHONPATH="$PWD/build/release/python${PYTHONPATH:+:$PYTHONPATH}" /usr/bin/python3 "$block" ;;
    *) bash -euo pipefail "$block" ;;
  esac
  count=$((count + 1))
done
if ((count == 0)); then
  echo "readme: no bash blocks found" >&2
  exit 1
fi
echo "readme: $count blocks ran"

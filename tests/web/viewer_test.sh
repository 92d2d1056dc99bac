#!/usr/bin/env bash
# ctest web.viewer: `sculptor view` in Debian's headless chromium (web/tests/viewer_test.mjs).
# Usage: tests/web/viewer_test.sh SCULPTOR_BIN WORK_DIR [--screenshot PNG]
# Exit 77 (ctest: skipped) when node, chromium or web/node_modules (`cd web && npm ci`) is absent.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
chromium="${CHROMIUM:-/usr/bin/chromium}"
skip() { echo "web.viewer: SKIPPED: $1" >&2; exit 77; }
command -v node >/dev/null 2>&1 || skip "node not found (Debian package nodejs)"
[[ -x "$chromium" ]] || skip "$chromium not found (Debian package chromium, or set CHROMIUM)"
[[ -d "$root/web/node_modules/playwright-core" ]] || skip "web/node_modules/playwright-core missing: run \`cd web && npm ci\`"
[[ -d "$root/web/node_modules/three" ]] || skip "web/node_modules/three missing: run \`cd web && npm ci\`"
rm -rf "$2"
mkdir -p "$2"
exec node "$root/web/tests/viewer_test.mjs" "$@"

#!/usr/bin/env bash
# The JS package's types (js/index.d.ts): they compile under tsc --strict with an ordinary page's and
# pipeline's use of them (types.ts), and they name exactly the fields the objects carry (fields.mjs,
# in Node on the wasm build). Debian's node-typescript (scripts/ci/setup.sh).
#   bash tests/js/test_types.sh REPO_DIR
set -euo pipefail
repo=$(realpath "$1")
here="$repo/tests/js"
if ! command -v tsc >/dev/null; then
  echo "test_types: tsc missing (node-typescript: bash scripts/ci/setup.sh)" >&2
  [ "${CI:-}" = true ] && exit 1 || exit 77
fi
(cd "$here" && tsc --noEmit --strict --target es2020 --module es2020 --moduleResolution node --lib es2020,dom types.ts)
echo "test_types: tsc --strict: index.d.ts and types.ts compile"
NODE_PATH=/usr/share/nodejs node "$here/fields.mjs" "$repo"

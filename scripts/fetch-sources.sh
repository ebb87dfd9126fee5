#!/usr/bin/env bash
# Fetches Debian source packages into a folder (apt-get source, adding a deb-src entry once), for the
# builds that compile dependencies themselves (scripts/build-wasm.sh, scripts/build-windows.sh). Quick
# when each package's folder is already there. Nothing fetched is kept in git.
#   bash scripts/fetch-sources.sh DEST PACKAGE...
set -euo pipefail
DEST="$1"; shift
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
mkdir -p "$DEST"
missing=()
for p in "$@"; do
  compgen -G "$DEST/$p-[0-9]*/" >/dev/null || missing+=("$p")
done
((${#missing[@]})) || exit 0
SRC_LIST=/etc/apt/sources.list.d/speechface-deb-src.sources
if ! grep -rqs "^Types:.*deb-src\|^deb-src" /etc/apt/sources.list /etc/apt/sources.list.d/; then
  echo "fetch-sources: adding a deb-src entry ($SRC_LIST)" >&2
  printf 'Types: deb-src\nURIs: http://deb.debian.org/debian\nSuites: bookworm bookworm-updates\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' |
    $SUDO tee "$SRC_LIST" >/dev/null
  $SUDO apt-get update -q >/dev/null
fi
(cd "$DEST" && apt-get source -q "${missing[@]}" >/dev/null 2>&1) || {
  # An index older than the archive names files it no longer has: refresh once and try again.
  $SUDO apt-get update -q >/dev/null
  (cd "$DEST" && apt-get source -q "${missing[@]}" >/dev/null 2>&1)
} || { echo "fetch-sources: apt-get source ${missing[*]} failed in $DEST (is deb.debian.org reachable?)" >&2; exit 1; }

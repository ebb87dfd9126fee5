#!/usr/bin/env bash
# Fetches Debian source packages into a folder (apt-get source, adding a deb-src entry once), for the
# builds that compile dependencies themselves (scripts/build-wasm.sh, scripts/build-windows.sh). Quick
# when each package's folder is already there. Nothing fetched is kept in git. PACKAGE/SUITE takes the
# package from another Debian suite (e.g. liblo/trixie: bookworm's liblo 0.31 source is gone from the
# mirror) through a private source list in DEST/.apt-SUITE, leaving the system's apt alone.
#   bash scripts/fetch-sources.sh DEST PACKAGE[/SUITE]...
set -euo pipefail
DEST="$1"; shift
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
mkdir -p "$DEST"
DEST="$(cd "$DEST" && pwd)"
missing=()
for p in "$@"; do
  name="${p%%/*}"
  compgen -G "$DEST/$name-[0-9]*/" >/dev/null && continue
  if [[ "$p" == */* ]]; then
    suite="${p#*/}" apt_dir="$DEST/.apt-${p#*/}"
    mkdir -p "$apt_dir/lists/partial" "$apt_dir/cache/archives/partial"
    echo "deb-src [signed-by=/usr/share/keyrings/debian-archive-keyring.gpg] http://deb.debian.org/debian $suite main" >"$apt_dir/sources.list"
    apt_opts=(-o "Dir::Etc::SourceList=$apt_dir/sources.list" -o Dir::Etc::SourceParts=/dev/null -o "Dir::State::Lists=$apt_dir/lists"
              -o "Dir::Cache=$apt_dir/cache" -o "Dir::State::status=/var/lib/dpkg/status")
    { apt-get -q "${apt_opts[@]}" update >/dev/null 2>&1 && (cd "$DEST" && apt-get -q "${apt_opts[@]}" source "$name" >/dev/null 2>&1); } ||
      { echo "fetch-sources: apt-get source $name from $suite failed in $DEST (is deb.debian.org reachable?)" >&2; exit 1; }
    continue
  fi
  missing+=("$p")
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

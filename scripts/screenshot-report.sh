#!/usr/bin/env bash
# Screenshots of the real HTML report, for the README (issue 5).
#
#   scripts/screenshot-report.sh [VERIFY ARGS…]
#
# 1. runs `cargo run --release -- verify --out target/report-shot [VERIFY ARGS…]` (YADE and
#    LIGGGHTS live where installed, stored references otherwise; verify's exit code 1 or 2 does
#    not stop the script, the report of a failing run is worth a picture too);
# 2. opens target/report-shot/report.html in headless Chromium (Debian package `chromium`; set
#    CHROMIUM to use another binary) and writes
#      docs/report.png        the top of the page: verdict banner, overview, first case's tables
#      docs/report-plots.png  a taller window, down to the first case's plots.
# Chromium runs with a throw-away profile and every network feature off; the report is
# self-contained, so nothing is fetched.
set -euo pipefail
cd "$(dirname "$0")/.."

CHROMIUM="${CHROMIUM:-/usr/bin/chromium}"
OUT=target/report-shot
if ! [ -x "$CHROMIUM" ]; then
  echo "screenshot-report: $CHROMIUM not found (apt-get install chromium, or set CHROMIUM)" >&2
  exit 2
fi

set +e
cargo run --release -- verify --out "$OUT" "$@"
code=$?
set -e
if [ "$code" -gt 1 ] && ! [ -f "$OUT/report.html" ]; then
  echo "screenshot-report: verify failed (exit $code) without writing a report" >&2
  exit "$code"
fi
echo "screenshot-report: verify exited $code"

mkdir -p docs
shot() { # shot OUTPUT.png WIDTH,HEIGHT
  local profile
  profile="$(mktemp -d)"
  "$CHROMIUM" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --hide-scrollbars --user-data-dir="$profile" --window-size="$2" \
    --screenshot="$1" "file://$PWD/$OUT/report.html" 2>/dev/null
  rm -rf "$profile"
  [ -s "$1" ] || { echo "screenshot-report: chromium wrote no $1" >&2; exit 2; }
  echo "screenshot-report: wrote $1"
}
shot docs/report.png 1400,2400
shot docs/report-plots.png 1400,4200

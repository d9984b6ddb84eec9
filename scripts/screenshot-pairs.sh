#!/usr/bin/env bash
# The screenshot of docs/img/report-crossdem-at-yade.png (issue 17): the checks and the |Δ|
# plots of every compared pair of one case, `crossdem@yade vs yade` among them.
#
#   scripts/screenshot-pairs.sh [CASE]        (default oblique-slide)
#
# Runs `verify CASE` (YADE and LIGGGHTS live where installed), keeps the case's section of
# report.html without its trace overlays (its engines, its checks and its differences, the part
# the picture is about) and photographs it in headless Chromium (Debian package `chromium`).
set -euo pipefail
cd "$(dirname "$0")/.."
CASE="${1:-oblique-slide}"
CHROMIUM="${CHROMIUM:-/usr/bin/chromium}"
OUT=target/report-pairs
set +e
cargo run --release -- verify "$CASE" --out "$OUT"
set -e
[ -f "$OUT/report.html" ] || { echo "screenshot-pairs: no report" >&2; exit 2; }
python3 - "$OUT/report.html" "$CASE" > "$OUT/pairs.html" <<'PY'
import sys
s = open(sys.argv[1]).read()
case = sys.argv[2]
head = s[: s.index("<main>") + len("<main>")]
a = s.index(f'<section class="case" id="case-{case}">')
sec = s[a : s.index("</section>", a)]
# The trace overlays sit between the checks and the differences.
cut, diffs = sec.index("<h3>Traces"), sec.index(f'<h3 id="case-{case}-differences"')
print(head + sec[:cut] + sec[diffs:] + "</section>\n</main></body></html>")
PY
profile="$(mktemp -d)"
"$CHROMIUM" --headless --no-sandbox --disable-gpu --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync \
  --hide-scrollbars --user-data-dir="$profile" --window-size=1400,2000 \
  --screenshot=docs/img/report-crossdem-at-yade.png "file://$PWD/$OUT/pairs.html" 2>/dev/null
rm -rf "$profile"
echo "screenshot-pairs: wrote docs/img/report-crossdem-at-yade.png"

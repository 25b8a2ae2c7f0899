#!/usr/bin/env bash
# Speed of `folio locate` against the OpenCV-Python SIFT script (scripts/opencv_python_locate.py)
# over a whole document set with one damage family, timed in the same run on the same files.
#
#   scripts/held-out-speed.sh [REFERENCES] [FAMILY] [COUNT] [METHOD]
#
# For every page under REFERENCES (default data/held-out, `<type>/<name>.png|jpg`) and every
# damage level, `folio tear` writes COUNT fragments (default 10; fragment k turned by the k-th
# angle of the rotation experiment) damaged by FAMILY (default archival) with the template at
# 1600 px. Then each side runs once per set, the template's features not cached beforehand
# (`folio locate` fills its cache on its first set of a page and reuses it for the page's other
# levels; the script extracts the template's SIFT for every call). Prints a Markdown summary:
# total wall time per side, and how many fragments each located within 8 px (`folio score`).
set -euo pipefail
cd "$(dirname "$0")/.."
references=${1:-data/held-out}
family=${2:-archival}
count=${3:-10}
method_args=()
if [ -n "${4:-}" ]; then method_args=(--method "$4"); fi
python=/usr/bin/python3   # Debian's python3-opencv belongs to the system interpreter

scripts/setup.sh >&2
cargo build --release -q -p folio
folio=$PWD/target/release/folio
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export FOLIO_CACHE_DIR="$work/cache" RUST_LOG=warn

now() { date +%s%N; }
# Fragments of a set's answers within 8 px; answers `folio score` refuses count as none, said.
located() {
    local count
    if count=$("$folio" score --truth "$1/truth.json" "$2" | jq -r '.located[0]'); then
        echo "$count"
    else
        echo "$2: not scored, counted as 0 located" >&2
        echo 0
    fi
}
folio_ns=0 python_ns=0 sets=0 fragments=0 folio_located=0 python_located=0
while IFS= read -r page; do
    for level in none medium strong very-strong; do
        set_dir="$work/set-$sets"
        "$folio" tear --page "$page" --count "$count" --rotate --level "$level" --family "$family" \
            --seed "$((sets + 1))" --out "$set_dir" >/dev/null
        files=("$set_dir"/fragment-*.png)
        start=$(now)
        "$folio" locate "${method_args[@]}" --template "$set_dir/template.png" "${files[@]}" >"$set_dir/folio.jsonl" || true
        folio_ns=$((folio_ns + $(now) - start))
        start=$(now)
        "$python" scripts/opencv_python_locate.py "$set_dir/template.png" "${files[@]}" >"$set_dir/python.jsonl"
        python_ns=$((python_ns + $(now) - start))
        folio_located=$((folio_located + $(located "$set_dir" "$set_dir/folio.jsonl")))
        python_located=$((python_located + $(located "$set_dir" "$set_dir/python.jsonl")))
        fragments=$((fragments + ${#files[@]}))
        sets=$((sets + 1))
        echo "set $sets: $(basename "$page") $level" >&2
    done
done < <(find "$references" -mindepth 2 -maxdepth 2 -type f \( -name '*.png' -o -name '*.jpg' \) | sort)

seconds() { awk -v ns="$1" 'BEGIN {printf "%.1f", ns / 1e9}'; }
echo "Set: \`$references\`, $family damage, $sets sets (page × level), $fragments fragments (turned), templates at 1600 px."
echo
echo "| | total wall time | located within 8 px |"
echo "|---|---|---|"
echo "| \`folio locate\` (${4:-the default method}) | $(seconds "$folio_ns") s | $folio_located/$fragments |"
echo "| OpenCV-Python SIFT + FLANN + RANSAC | $(seconds "$python_ns") s | $python_located/$fragments |"

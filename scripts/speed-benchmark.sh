#!/usr/bin/env bash
# Speed benchmark of `folio locate` against the straightforward OpenCV-Python script
# (scripts/opencv_python_locate.py), timed in the same run on the same 100 fragments.
#
#   scripts/speed-benchmark.sh [PAGE] [COUNT] [METHOD]
#
# Builds the release binary, tears COUNT fragments (default 100) from PAGE (default the 1882
# letter) at 1600 px, warms folio's template cache once, then times 3 whole calls of each side
# and prints a Markdown summary: wall time per call (median of 3), folio's median time per
# fragment with the template cached (median of the 3 calls' medians), and how many fragments
# each side located within 8 px. METHOD is a `folio locate --method` (default: its default).
set -euo pipefail
cd "$(dirname "$0")/.."
page=${1:-data/references/handwritten/letter-1882.jpg}
count=${2:-100}
method_args=()
if [ -n "${3:-}" ]; then method_args=(--method "$3"); fi
runs=3
python=/usr/bin/python3   # Debian's python3-opencv belongs to the system interpreter

scripts/setup.sh >&2
cargo build --release -q -p folio
folio=target/release/folio
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export FOLIO_CACHE_DIR="$work/cache" RUST_LOG=warn

"$folio" tear --page "$page" --count "$count" --rotate --out "$work/f" >&2
fragments=("$work"/f/fragment-*.png)
"$folio" locate "${method_args[@]}" --template "$work/f/template.png" "${fragments[@]}" >/dev/null   # fills the cache

now() { date +%s%N; }
for run in $(seq "$runs"); do
    start=$(now)
    "$folio" locate "${method_args[@]}" --template "$work/f/template.png" "${fragments[@]}" >"$work/folio-$run.jsonl"
    echo "folio $(($(now) - start))" >>"$work/times"
    start=$(now)
    "$python" scripts/opencv_python_locate.py "$work/f/template.png" "${fragments[@]}" >"$work/python-$run.jsonl"
    echo "python $(($(now) - start))" >>"$work/times"
done

"$python" - "$work" "$runs" "$page" "${3:-the default method}" <<'PY'
import json, statistics, sys, cv2
work, runs, page, method = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
times = {}
for line in open(f"{work}/times"):
    side, seconds = line.split()
    times.setdefault(side, []).append(int(seconds) / 1e9)
truth = {t["file"]: t["matrix"] for t in json.load(open(f"{work}/f/truth.json"))}

def good(path):
    n = 0
    for line in open(path):
        r = json.loads(line)
        if not r.get("found"):
            continue
        name = r["fragment"].rsplit("/", 1)[-1]
        h, w = cv2.imread(r["fragment"], cv2.IMREAD_UNCHANGED).shape[:2]
        m, t = r["matrix"], truth[name]
        err = 0.0
        for x, y in [(0, 0), (w - 1, 0), (w - 1, h - 1), (0, h - 1)]:
            px, py = m[0][0] * x + m[0][1] * y + m[0][2], m[1][0] * x + m[1][1] * y + m[1][2]
            tx, ty = t[0][0] * x + t[0][1] * y + t[0][2], t[1][0] * x + t[1][1] * y + t[1][2]
            err += ((px - tx) ** 2 + (py - ty) ** 2) ** 0.5 / 4
        n += err <= 8.0
    return n

per_fragment = statistics.median(
    statistics.median(json.loads(l)["ms"] for l in open(f"{work}/folio-{run}.jsonl")) for run in range(1, runs + 1)
)
print(f"Page: `{page}` at 1600 px, {len(truth)} fragments (rotated, undamaged), {runs} runs each side.\n")
print("| | wall time per call (median) | located within 8 px |")
print("|---|---|---|")
print(f"| `folio locate` ({method}, template cached) | {statistics.median(times['folio']):.2f} s | {good(f'{work}/folio-1.jsonl')}/{len(truth)} |")
print(f"| OpenCV-Python SIFT + FLANN + RANSAC | {statistics.median(times['python']):.2f} s | {good(f'{work}/python-1.jsonl')}/{len(truth)} |")
print(f"\n`folio locate` median time per fragment, template cached: {per_fragment:.1f} ms")
PY

#!/usr/bin/env bash
# Remakes docs/images/in_photo_montage.jpg: the photo view (`facetween morph --views photo`) at
# t = 0, 0.5 and 1, then the 2D photo morph (`facetween morph2d`, the paper's Fig. 7) at 0.5 for
# comparison, one row per pair (a smile, a smile with teeth, a mouth opening, eyes closing); wide
# photos are cut to the square in their middle. Usage, from the repository root:
#   bash docs/images/make_in_photo_montage.sh [SHARED_DIR]    (default ../shared)
set -euo pipefail
shared=${1:-../shared}
bin=${FACETWEEN:-build/bin/facetween}
cell=360
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
n=0
for pair in "london_001_neutral.jpg london_001_smile.jpg" \
            "london_006_neutral.jpg london_006_smile.jpg" \
            "yale_s01_normal.gif yale_s01_surprised.gif" \
            "webcam_A_eyes_open.jpg webcam_A_eyes_closed.jpg"; do
  read -r a b <<<"$pair"
  a="$shared/faces/pairs/$a"
  b="$shared/faces/pairs/$b"
  # Three frames: t = 0, 0.5, 1 (linear easing), the photo at `cell` pixels high.
  "$bin" morph "$a" "$b" -o "$work/job$n" --views photo --size "$cell" --frames 3 \
    --no-gif --no-glb --no-meshes >/dev/null 2>&1
  "$bin" morph2d "$a" "$b" -o "$work/flat$n" --frames 3 >/dev/null 2>&1
  square="crop='min(iw,ih)':'min(iw,ih)':'(iw-min(iw,ih))/2':'(ih-min(iw,ih))/2',scale=$cell:$cell"
  for k in 0 1 2; do
    ffmpeg -loglevel error -y -i "$work/job$n/morph.mp4" -vf "select=eq(n\\,$k),$square" \
      -frames:v 1 "$work/f${n}_$k.png"
  done
  ffmpeg -loglevel error -y -i "$work/flat$n/frames/frame_001.png" -vf "$square" \
    "$work/f${n}_3.png"
  ffmpeg -loglevel error -y -i "$work/f${n}_0.png" -i "$work/f${n}_1.png" -i "$work/f${n}_2.png" \
    -i "$work/f${n}_3.png" -filter_complex "hstack=4" "$work/row$n.png"
  n=$((n + 1))
done
inputs=()
for ((k = 0; k < n; ++k)); do inputs+=(-i "$work/row$k.png"); done
ffmpeg -loglevel error -y "${inputs[@]}" -filter_complex "vstack=$n" -q:v 3 \
  docs/images/in_photo_montage.jpg
echo "wrote docs/images/in_photo_montage.jpg ($n rows)"

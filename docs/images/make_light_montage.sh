#!/usr/bin/env bash
# Remakes docs/images/light_montage.jpg: per row one pair and shading, front and side views at
# t = 0, 0.5 and 1, cut from the sheets `facetween morph` writes. Usage, from the repository root:
#   bash docs/images/make_light_montage.sh [SHARED_DIR]    (default ../shared)
set -euo pipefail
shared=${1:-../shared}
bin=${FACETWEEN:-build/bin/facetween}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
rows=(
  "lighting/yale_s01_leftlight.gif lighting/yale_s01_rightlight.gif relit"
  "lighting/yale_s01_leftlight.gif lighting/yale_s01_rightlight.gif studio"
  "pairs/london_005_neutral.jpg pairs/london_005_smile.jpg relit"
  "pairs/sadtalker_B_happy.png pairs/sadtalker_B_sad.png relit"
  "pairs/webcam_B_neutral.jpg pairs/webcam_B_smile.jpg relit"
  "pairs/webcam_B_neutral.jpg pairs/webcam_B_smile.jpg studio"
)
n=0
for row in "${rows[@]}"; do
  read -r a b shading <<<"$row"
  out="$work/job$n"
  "$bin" morph "$shared/faces/$a" "$shared/faces/$b" -o "$out" --shading "$shading" \
    --no-video --no-gif --no-glb --no-meshes >/dev/null 2>&1
  # The sheet: a label band, then the front and the side row of 11 frames t = 0.0 .. 1.0.
  read -r width height < <(ffprobe -v error -select_streams v -show_entries stream=width,height \
    -of csv=s=x:p=0 "$out/sheet.png" | tr x ' ')
  cell=$((width / 11)) band=$((height - 2 * cell))
  cuts=()
  for r in 0 1; do
    for c in 0 5 10; do
      cuts+=("crop=$cell:$cell:$((c * width / 11)):$((band + r * cell)),scale=256:256")
    done
  done
  args=()
  filter=""
  for k in "${!cuts[@]}"; do
    args+=(-i "$out/sheet.png")
    filter+="[$k]${cuts[$k]}[c$k];"
  done
  filter+="[c0][c1][c2][c3][c4][c5]hstack=6"
  ffmpeg -loglevel error -y "${args[@]}" -filter_complex "$filter" "$work/row$n.png"
  n=$((n + 1))
done
inputs=()
for ((k = 0; k < n; ++k)); do inputs+=(-i "$work/row$k.png"); done
ffmpeg -loglevel error -y "${inputs[@]}" -filter_complex "vstack=$n" -q:v 3 \
  docs/images/light_montage.jpg
echo "wrote docs/images/light_montage.jpg ($n rows)"

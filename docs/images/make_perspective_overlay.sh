#!/usr/bin/env bash
# Remakes docs/images/perspective_30cm.jpg: the phone photo taken at about 30 cm fitted with the
# orthographic camera (left) and the pinhole (right), each fit's overlay (facetween fit's
# photo_1_fit.png: the model's wireframe, the landmarks in green and their fitted vertices in
# red), cropped to the head; and docs/images/perspective_renders.jpg: the morph of the 30 cm ->
# 45 cm pair at t = 0, front and side, orthographic (left) and pinhole (right). Usage, from the
# repository root, after building:
#   bash docs/images/make_perspective_overlay.sh [SHARED_DIR]    (default ../shared)
set -euo pipefail
shared="${1:-../shared}"
photo="$shared/faces/distance/stim_zoom_30cm.jpg"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
for camera in orthographic perspective; do
  build/bin/facetween fit "$photo" -o "$work/$camera" --camera "$camera" -q
done
# The head of the 1152 x 1536 photo: x 300..900, y 230..1180.
crop="crop=600:950:300:230,scale=360:-1"
ffmpeg -loglevel error -y -i "$work/orthographic/photo_1_fit.png" \
  -i "$work/perspective/photo_1_fit.png" \
  -filter_complex "[0]$crop[a];[1]$crop[b];[a][b]hstack" -q:v 3 docs/images/perspective_30cm.jpg
for camera in orthographic perspective; do
  build/bin/facetween morph "$photo" "$shared/faces/distance/stim_zoom_45cm.jpg" \
    -o "$work/morph_$camera" --camera "$camera" --no-video --no-gif --no-glb --no-meshes -q
done
# The sheet's first column (t = 0): its label row, then the front and the side view.
first="crop=iw/11:ih:0:0"
ffmpeg -loglevel error -y -i "$work/morph_orthographic/sheet.png" \
  -i "$work/morph_perspective/sheet.png" \
  -filter_complex "[0]$first[a];[1]$first[b];[a][b]hstack,scale=640:-1" -q:v 3 \
  docs/images/perspective_renders.jpg

#!/usr/bin/env bash
# The montage the make_*_montage.sh scripts share: per row one `facetween morph` job, its front
# and side views at t = 0, 0.5 and 1 cut from the sheet the job writes, rows stacked into one
# JPEG. Source it, then: montage OUTPUT CELL_PX SHARED_DIR "A B SHADING [MORPH FLAGS...]" ...
# (A and B relative to SHARED_DIR/faces). $FACETWEEN names the binary (build/bin/facetween).
montage() {
  local output=$1 cell_px=$2 shared=$3
  shift 3
  local bin=${FACETWEEN:-build/bin/facetween}
  local work
  work=$(mktemp -d)
  local n=0 row a b shading flags
  for row in "$@"; do
    read -r a b shading flags <<<"$row"
    local out="$work/job$n"
    # shellcheck disable=SC2086  # the row's flags are words
    "$bin" morph "$shared/faces/$a" "$shared/faces/$b" -o "$out" --shading "$shading" \
      --size "$cell_px" --no-video --no-gif --no-glb --no-meshes $flags >/dev/null 2>&1
    # The sheet: a label band, then the front and the side row of 11 frames t = 0.0 .. 1.0.
    local width height
    read -r width height < <(ffprobe -v error -select_streams v \
      -show_entries stream=width,height -of csv=s=x:p=0 "$out/sheet.png" | tr x ' ')
    local cell=$((width / 11))
    local band=$((height - 2 * cell))
    local args=() filter="" k=0 r c
    for r in 0 1; do
      for c in 0 5 10; do
        args+=(-i "$out/sheet.png")
        filter+="[$k]crop=$cell:$cell:$((c * width / 11)):$((band + r * cell)),"
        filter+="scale=$cell_px:$cell_px[c$k];"
        k=$((k + 1))
      done
    done
    filter+="[c0][c1][c2][c3][c4][c5]hstack=6"
    ffmpeg -loglevel error -y "${args[@]}" -filter_complex "$filter" "$work/row$n.png"
    n=$((n + 1))
  done
  local inputs=()
  for ((k = 0; k < n; ++k)); do inputs+=(-i "$work/row$k.png"); done
  ffmpeg -loglevel error -y "${inputs[@]}" -filter_complex "vstack=$n" -q:v 3 "$output"
  rm -rf "$work"
  echo "wrote $output ($n rows)"
}

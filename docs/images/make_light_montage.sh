#!/usr/bin/env bash
# Remakes docs/images/light_montage.jpg: per row one pair and shading, front and side views at
# t = 0, 0.5 and 1, cut from the sheets `facetween morph` writes. Usage, from the repository root:
#   bash docs/images/make_light_montage.sh [SHARED_DIR]    (default ../shared)
set -euo pipefail
source "$(dirname "$0")/montage.sh"
montage docs/images/light_montage.jpg 256 "${1:-../shared}" \
  "lighting/yale_s01_leftlight.gif lighting/yale_s01_rightlight.gif relit" \
  "lighting/yale_s01_leftlight.gif lighting/yale_s01_rightlight.gif studio" \
  "pairs/london_005_neutral.jpg pairs/london_005_smile.jpg relit" \
  "pairs/sadtalker_B_happy.png pairs/sadtalker_B_sad.png relit" \
  "pairs/webcam_B_neutral.jpg pairs/webcam_B_smile.jpg relit" \
  "pairs/webcam_B_neutral.jpg pairs/webcam_B_smile.jpg studio" \
  "pairs/webcam_C_neutral.jpg pairs/webcam_C_smile.jpg relit"

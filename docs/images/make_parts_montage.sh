#!/usr/bin/env bash
# Remakes docs/images/parts_montage.jpg: the eyes and the mouth's interior on a smile with teeth,
# a mouth opening and eyes closing, front and side views at t = 0, 0.5 and 1 (relit shading),
# then the first pair again with --no-eyes --no-mouth (the model's mask, as before). Usage, from
# the repository root:
#   bash docs/images/make_parts_montage.sh [SHARED_DIR]    (default ../shared)
set -euo pipefail
source "$(dirname "$0")/montage.sh"
montage docs/images/parts_montage.jpg 320 "${1:-../shared}" \
  "pairs/london_006_neutral.jpg pairs/london_006_smile.jpg relit" \
  "pairs/yale_s01_normal.gif pairs/yale_s01_surprised.gif relit" \
  "pairs/webcam_A_eyes_open.jpg pairs/webcam_A_eyes_closed.jpg relit" \
  "pairs/london_006_neutral.jpg pairs/london_006_smile.jpg relit --no-eyes --no-mouth"

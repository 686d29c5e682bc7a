#!/usr/bin/env bash
# facetween setup: system packages, model data, a sample photo pair, and the build.
#
#   bash scripts/setup.sh            install + fetch data + configure and build in build/
#   bash scripts/setup.sh --demo     the same, then run the main job on the sample pair
#   bash scripts/setup.sh --no-build only packages and data
#
# The build also installs the Python package (python/, pyproject.toml) into the virtual
# environment .venv (python3 -m venv --system-site-packages, so Debian's numpy is seen), so that
# `.venv/bin/python -c "import facetween"` works.
#
# Idempotent: packages already installed, data already cached (and checksummed) and an
# up-to-date build are left as they are. Environment:
#   FACETWEEN_DATA     a folder holding the Surrey Face Model files (else ../shared/models/sfm
#                      beside the project, else they are downloaded from eos's repository)
#   XDG_CACHE_HOME     cache root (default ~/.cache); data goes to $XDG_CACHE_HOME/facetween
#   FACETWEEN_BUILD_DIR  build folder (default build/)
#   CMAKE_ARGS         extra arguments for the CMake configure step
#   FACETWEEN_PYTHON   the Python the package is built for and .venv made from (default
#                      Debian's /usr/bin/python3, where the python3-* packages are)
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cache="${XDG_CACHE_HOME:-$HOME/.cache}/facetween"
build_dir="${FACETWEEN_BUILD_DIR:-$root/build}"
python="${FACETWEEN_PYTHON:-/usr/bin/python3}"
demo=0
build=1
for arg in "$@"; do
  case "$arg" in
    --demo) demo=1 ;;
    --no-build) build=0 ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    *) echo "setup.sh: unknown option $arg (see --help)" >&2; exit 2 ;;
  esac
done

say() { printf 'setup: %s\n' "$*" >&2; }
die() { printf 'setup: error: %s\n' "$*" >&2; exit 1; }

# --- 1. System packages: the one list of everything facetween needs from Debian 12. ----------
packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config git clang-format
  # libraries
  libeigen3-dev libopencv-dev libdlib-dev libdlib-data libblas-dev liblapack-dev
  libjpeg-dev libpng-dev libwebp-dev libtiff-dev libgif-dev libstb-dev libdeflate-dev
  libcereal-dev libtoml11-dev nlohmann-json3-dev libcli11-dev libfmt-dev libspdlog-dev libssl-dev
  libtinygltf-dev libavcodec-dev libavformat-dev libavutil-dev libswscale-dev
  libegl-dev libopengl-dev libgles-dev libegl-mesa0 libgl1-mesa-dri libglfw3-dev libimgui-dev
  # the Python package, its tests and examples
  python3-dev python3-venv python3-numpy pybind11-dev python3-setuptools python3-wheel
  python3-pytest python3-matplotlib
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev ffmpeg xvfb xauth
  # fuzzers and sanitizer builds (.ci/run, scripts/fuzz.sh, scripts/sanitize.sh): clang with
  # libFuzzer and the sanitizer runtimes; GCC's AddressSanitizer runtime
  clang libclang-rt-14-dev libasan8 libubsan1
  # the batch runner's Slurm test (scripts/slurm_local.sh, tests/batch/slurm_test.sh)
  slurm-wlm munge
)
sudo_cmd=""
[ "$(id -u)" -ne 0 ] && sudo_cmd=sudo
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  say "installing ${#missing[@]} Debian packages: ${missing[*]}"
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || die "not root and no sudo: run 'apt-get install ${missing[*]}' as root"
  fi
  $sudo_cmd env DEBIAN_FRONTEND=noninteractive apt-get update -q
  $sudo_cmd env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}"
else
  say "all ${#packages[@]} Debian packages present"
fi
# Node.js runs the Khronos glTF validator in the tests; any Node.js >= 18 will do (Debian's, or
# one the machine already has).
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
  say "installing Node.js and npm (Debian packages nodejs npm)"
  ${sudo_cmd:-} env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends nodejs npm
fi

# The Khronos glTF validator (npm package gltf-validator, version pinned in package-lock.json),
# which the tests run on every .glb the tool writes.
validator="$root/tools/gltf-validator"
if [ ! -f "$validator/node_modules/gltf-validator/package.json" ]; then
  say "installing the glTF validator (npm ci in tools/gltf-validator)"
  (cd "$validator" && npm ci --no-audit --no-fund --loglevel=error) || die "npm ci in $validator failed"
fi

# --- 2. Data: model files and a sample pair, each checked against its SHA-256. ---------------
fetch() {  # fetch NAME SHA256 DEST_DIR SOURCE_DIR URL
  local name=$1 sum=$2 dest=$3 src=$4 url=$5 file="$3/$1"
  if [ -f "$file" ] && echo "$sum  $file" | sha256sum -c --status; then return 0; fi
  mkdir -p "$dest"
  if [ -n "$src" ] && [ -f "$src/$name" ]; then
    install -m 644 "$src/$name" "$file.part"
  else
    command -v curl >/dev/null || die "$name: not in ${src:-any data folder} and curl is missing to download it"
    say "downloading $url"
    curl -fsSL --retry 3 -o "$file.part" "$url" || { rm -f "$file.part"; die "download of $url failed"; }
  fi
  if ! echo "$sum  $file.part" | sha256sum -c --status; then
    rm -f "$file.part"
    die "$name: checksum mismatch (expected $sum); the copy in ${src:-the download} is corrupt"
  fi
  mv -f "$file.part" "$file"
}

model_src=""
for candidate in "${FACETWEEN_DATA:-}" "$root/../shared/models/sfm"; do
  if [ -n "$candidate" ] && [ -f "$candidate/sfm_shape_3448.bin" ]; then model_src=$candidate; break; fi
done
eos_url=https://github.com/patrikhuber/eos/raw/v1.5.0/share
model_sums=$(cat <<'SUMS'
43750338ae533e7fb981e924b6f67ebde3d292f15ec4fc886ae5af14308ad980 sfm_shape_3448.bin
a77c81712fc5e8b08a1be4cd2824d51514e5bde6578109ae5240dfb3489efd43 expression_blendshapes_3448.bin
810810c457184526c7d54305ecbc5da764e2431b5e66025d921a7d424aebfac9 ibug_to_sfm.txt
c9e69bfa995ab19ac6b27abb07729eb0520a00bb192be12426ca6bce76f3fded sfm_model_contours.json
5934e5ec34dd6779fda06d28a1f8d02ca9a238bff882e5ccd6da5af9fffe61d5 sfm_3448_edge_topology.json
d26e02dbb2cf72bfa88bc6bf6f175bf261bae7aff00509cc0ff277675f2fff47 sfm_reference_symmetry.txt
SUMS
)
while read -r sum name; do
  fetch "$name" "$sum" "$cache/sfm" "$model_src" "$eos_url/$name"
done <<<"$model_sums"
# facetween checks every model file it reads against $cache/sfm/SHA256SUMS (sha256sum's format),
# so corruption after setup is found at run time. Written whole and renamed into place; lines of
# files not installed here are not kept.
sums_file="$cache/sfm/SHA256SUMS"
sums_tmp=$(mktemp "$cache/sfm/.SHA256SUMS.XXXXXX")
awk '{ printf "%s  %s\n", $1, $2 }' <<<"$model_sums" >"$sums_tmp" && chmod 644 "$sums_tmp" ||
  { rm -f "$sums_tmp"; die "cannot write $sums_file"; }
if cmp -s "$sums_tmp" "$sums_file"; then rm -f "$sums_tmp"; else mv -f "$sums_tmp" "$sums_file"; fi
say "model files in $cache/sfm (checksums verified, listed in $sums_file)"

faces_src=""
[ -d "$root/../shared/faces/pairs" ] && faces_src="$root/../shared/faces/pairs"
stim_url=https://github.com/debruine/webmorphR.stim/raw/master/inst
fetch london_001_neutral.jpg bccc0f2594c27555d370988cc186c8706f65c15e2b95e2bf7ace01df3702e709 \
  "$cache/samples" "$faces_src" "$stim_url/neutral_front/001_03.jpg"
fetch london_001_smile.jpg bd9ef85794d7fb2aaac1b2f231e346a74514d7583376030b760d7fd7b62e537b \
  "$cache/samples" "$faces_src" "$stim_url/smiling_front/001_08.jpg"
say "sample pair in $cache/samples (London Face Research Lab, CC BY 4.0)"

# --- 3. Build. -------------------------------------------------------------------------------
if ((build)); then
  # shellcheck disable=SC2086
  cmake -S "$root" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=Release \
    -DPython3_EXECUTABLE="$python" ${CMAKE_ARGS:-} >/dev/null
  cmake --build "$build_dir"
  say "built $build_dir/bin/facetween"

  # The Python package into .venv: pip builds it through setup.py, which reuses $build_dir (the
  # module is built already); offline, from Debian's setuptools.
  venv="$root/.venv"
  [ -x "$venv/bin/python" ] || "$python" -m venv --system-site-packages "$venv" ||
    die "cannot create $venv (Debian: python3-venv)"
  FACETWEEN_BUILD_DIR="$build_dir" "$venv/bin/python" -m pip install -q --no-build-isolation \
    --no-index "$root" || die "pip install of the Python package into $venv failed"
  say "Python package facetween $("$venv/bin/python" -c 'import facetween; print(facetween.__version__)') in $venv"
fi

# --- 4. Demo: the main job on the sample pair. -----------------------------------------------
if ((demo)); then
  out="$root/out/demo"
  "$build_dir/bin/facetween" morph "$cache/samples/london_001_neutral.jpg" \
    "$cache/samples/london_001_smile.jpg" -o "$out" --force
  say "open $out/sheet.png, $out/morph.mp4 or $out/morph.glb; $out/report.json has the figures"
fi

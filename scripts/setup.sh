#!/usr/bin/env bash
# One-command setup for a fresh Debian 12 machine: installs every Debian package the project
# needs, then configures and builds. Idempotent: rerunning only rebuilds what changed.
#
#   scripts/setup.sh            install packages, configure, build (build/)
#   SKIP_APT=1 scripts/setup.sh skip the package step (already installed)
#   BUILD_DIR=dir BUILD_TYPE=Debug CMAKE_ARGS="..." scripts/setup.sh
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build_dir=${BUILD_DIR:-$repo/build}
build_type=${BUILD_TYPE:-Release}
jobs=${JOBS:-2}

packages=(
  # toolchain
  g++ cmake ninja-build ccache pkg-config git clang-format
  # libraries (DESIGN.md "Dependencies")
  libtorch-dev libopencv-dev libeigen3-dev libspdlog-dev libfmt-dev libboost-dev
  libgtest-dev libgmock-dev libbenchmark-dev libyaml-cpp-dev nlohmann-json3-dev libcli11-dev
  libturbojpeg0-dev
  # zlib: the MakeHuman pack's gzipped morph targets (src/sim/makehuman_formats.cpp)
  zlib1g-dev
  # Gloo's headers: c10d's ProcessGroupGloo (data-parallel training, src/model/data_parallel.cpp)
  # includes them; libtorch already links the library
  libgloo-dev
  # HDF5 (serial): EgoCap's training annotations (Ego_pose_stereo_cleaned.hdf5, src/data)
  libhdf5-dev
  # (no libsystemd: the sd_notify protocol is one datagram, implemented in src/pipeline; no
  # libv4l: capture talks to the kernel's V4L2 ioctls directly, through linux/videodev2.h)
  # systemd-analyze checks the unit file in the tests; python3 runs the example client's test
  systemd python3
  # real CMU motion-capture takes (BVH) for synthetic data on machines without ../shared/data
  assimp-testmodels
  # liblo's oscdump: a real OSC receiver for the VMC output's test
  liblo-tools
  # libFuzzer for the fuzz targets (scripts/fuzz.sh, -DEGO3DPOSE_FUZZ=ON with clang)
  clang libclang-rt-14-dev
  # Photographs for the synthetic rooms and outdoor scenes (docs/datasets.md "Photographs"):
  # floors and walls from UFO:AI's texture pack (unpacked below), skies and landscapes from
  # lomiri-wallpapers-16.04 and extremetuxracer-data
  ufoai-textures lomiri-wallpapers-16.04 extremetuxracer-data unzip
  # Debian's libtorch links the reference BLAS by default (~6.5 GFLOP/s for a 4096^2 sgemm on
  # a 2-core machine); OpenBLAS through the BLAS alternatives gives 150-250 GFLOP/s, and every
  # Linear layer goes through BLAS.
  libopenblas0-openmp
  # headless Chromium for the browser viewer's test (tests/viewer/test_viewer.mjs)
  chromium
)
# Node.js and npm bundle the browser viewer (viewer/, cmake/Viewer.cmake). Debian's only where
# there is no npm yet: a machine with Node.js from elsewhere (e.g. nodesource's nodejs, which
# ships its own npm) keeps it, since Debian's npm package conflicts with that nodejs.
if ! command -v npm >/dev/null 2>&1; then
  packages+=(nodejs npm)
fi

as_root() {
  if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi
}

if [ -z "${SKIP_APT:-}" ]; then
  missing=()
  for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "setup: installing ${missing[*]}"
    as_root apt-get update -q
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}"
  else
    echo "setup: all ${#packages[@]} Debian packages already installed"
  fi
  # Make sure the BLAS alternatives point at OpenBLAS (installing it normally does this, but a
  # machine where someone pinned the reference BLAS by hand keeps its manual choice).
  for alt in libblas.so.3-x86_64-linux-gnu liblapack.so.3-x86_64-linux-gnu; do
    target=$(update-alternatives --list "$alt" 2>/dev/null | grep openblas-openmp | head -n 1 || true)
    if [ -n "$target" ]; then as_root update-alternatives --set "$alt" "$target" >/dev/null; fi
  done
fi

# UFO:AI's floor and wall photographs come in one zip (.pk3): the groups the synth configs name
# are unpacked once into data/photos/ufoai (EGO3DPOSE_PHOTOS elsewhere), through a temporary
# folder so an interrupted unpack is never taken for a finished one.
photos=${EGO3DPOSE_PHOTOS:-$repo/data/photos}
pk3=/usr/share/games/ufoai/base/0textures.pk3
if [ -f "$pk3" ] && [ ! -f "$photos/ufoai/.unpacked" ]; then
  rm -rf "$photos/ufoai.partial"
  mkdir -p "$photos/ufoai.partial"
  unzip -q -o "$pk3" 'textures/tex_buildings/*' 'textures/tex_mattn/*' 'textures/tex_nature/*' \
    'textures/tex_streets/*' 'textures/tex_material/*' 'textures/tex_terrain/*' \
    'textures/tex_dirt/*' 'textures/tex_pics/*' 'textures/tex_base/lab_*' \
    'textures/tex_base/wall*' 'textures/tex_misc/laminate*' 'textures/tex_furniture/jap_carpet*' \
    -x '*_nm.png' '*_gm.*' '*_sm.*' '*_g.png' -d "$photos/ufoai.partial"
  touch "$photos/ufoai.partial/.unpacked"
  rm -rf "$photos/ufoai"
  mv "$photos/ufoai.partial" "$photos/ufoai"
  echo "setup: unpacked UFO:AI's photographs into $photos/ufoai"
fi

# ccache keyed on paths relative to the checkout, so a fresh clone (CI) reuses earlier builds.
export CCACHE_BASEDIR="$repo" CCACHE_NOHASHDIR=true
cmake -S "$repo" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE="$build_type" ${CMAKE_ARGS:-}
cmake --build "$build_dir" -j "$jobs"
echo "setup: built in $build_dir"

# The demo's replay sequence (scripts/demo.sh, config/ego3dpose.yaml): one rendered take, made
# here rather than committed (24 MB of PNGs). Deterministic for the seed.
if [ -z "${SKIP_DEMO:-}" ] && [ -x "$build_dir/bin/ego3dpose" ] && [ ! -f "$repo/demo/sequence/mav0/cam1/data.csv" ]; then
  echo "setup: rendering the demo sequence into demo/sequence"
  "$build_dir/bin/ego3dpose" synth --sequence --out "$repo/demo/sequence" --frames 300 --seed 2026
fi

#!/usr/bin/env bash
# Installs what building, testing and the main job need, when it is missing:
# Debian packages (C compiler and binutils for the FMU binaries and their checks;
# cmake and libclang-dev for sundials-sys, which the CVODE-based FMUs build;
# python3-venv where the system Python lacks it; the Windows toolchain and wine
# for the FMUs' win64 binaries) and, in a virtual environment
# at .venv/ (so a system Python that refuses pip installs is left alone), the
# Python packages: fmpy for the interop tests (with scipy, which its cross-check
# rule needs), pytest, matplotlib for plots; Debian's chromium and Playwright (from
# PyPI) to drive it, for the live view's tests and screenshots.
# Scripts then use .venv/bin/python.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: cargo is not installed; install the Rust toolchain (rustup) first" >&2
  exit 1
fi

missing=()
command -v cc >/dev/null 2>&1 || missing+=(gcc)
command -v readelf >/dev/null 2>&1 || missing+=(binutils)
command -v cmake >/dev/null 2>&1 || missing+=(cmake)
dpkg -s libclang-dev >/dev/null 2>&1 || missing+=(libclang-dev)
command -v python3 >/dev/null 2>&1 || missing+=(python3)
# ip (network namespaces) for the test of the rig network with an intruder.
command -v ip >/dev/null 2>&1 || missing+=(iproute2)
# The FMUs' Windows binaries: Debian's rustc-web with its standard library's
# sources (built for Windows by -Zbuild-std: rustup cannot fetch a Windows
# standard library here), mingw-w64's gcc as linker and C compiler, and wine64
# to run them in the tests.
[ -x /usr/bin/rustc ] && [ -x /usr/bin/cargo ] || missing+=(rustc-web cargo-web)
[ -f /usr/lib/rustlib/src/rust/library/std/Cargo.toml ] || missing+=(rust-web-src)
command -v x86_64-w64-mingw32-gcc >/dev/null 2>&1 || missing+=(gcc-mingw-w64-x86-64)
[ -x /usr/lib/wine/wine64 ] || missing+=(wine64)
# Chromium for the live view's browser tests and the main job's screenshot of it
# (driven by Playwright, which uses this browser: it cannot fetch its own here).
[ -x /usr/bin/chromium ] || missing+=(chromium)
if command -v python3 >/dev/null 2>&1 && [ ! -x .venv/bin/python ] && ! python3 -c "import ensurepip, venv" >/dev/null 2>&1; then
  missing+=(python3-venv)
fi
if [ ${#missing[@]} -gt 0 ]; then
  sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  echo "setup: installing Debian packages: ${missing[*]}"
  $sudo apt-get update -qq
  cargo_before=$(command -v cargo)
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  if [ "$(command -v cargo)" != "$cargo_before" ]; then
    echo "setup: warning: \`cargo\` is now $(command -v cargo), not $cargo_before (rustup's);" \
      "put ~/.cargo/bin first in PATH: Debian's cargo is for the Windows build only" >&2
  fi
fi

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating the Python environment .venv"
  python3 -m venv .venv
fi
if ! .venv/bin/python -c "import fmpy, pytest, matplotlib, scipy" >/dev/null 2>&1; then
  echo "setup: installing Python packages into .venv: fmpy pytest matplotlib scipy"
  .venv/bin/python -m pip install -q --disable-pip-version-check "fmpy==0.3.32" pytest matplotlib scipy
fi
# zig and cargo-zigbuild (prebuilt, from PyPI) for the FMUs' Linux binaries,
# linked against glibc 2.17; pyelftools and pefile to check the binaries.
if ! .venv/bin/python -c "import ziglang, elftools, pefile" >/dev/null 2>&1 || [ ! -x .venv/bin/cargo-zigbuild ]; then
  echo "setup: installing into .venv: ziglang cargo-zigbuild pyelftools pefile"
  .venv/bin/python -m pip install -q --disable-pip-version-check "ziglang==0.17.1" "cargo-zigbuild==0.24.1" pyelftools pefile
fi
# Playwright drives Debian's chromium (above) for the live view's tests.
if ! .venv/bin/python -c "import playwright.sync_api" >/dev/null 2>&1; then
  echo "setup: installing Python packages into .venv: playwright"
  .venv/bin/python -m pip install -q --disable-pip-version-check "playwright==1.66.1"
fi
# The Python package biocosim (python/): numpy, pandas and tomli-w for it, pyarrow
# and Dask for its sweeps, nbclient and ipykernel to execute the example notebook,
# maturin to build it.
if ! .venv/bin/python -c "import maturin, pandas, pyarrow, distributed, tomli_w, nbclient, ipykernel" >/dev/null 2>&1; then
  echo "setup: installing Python packages into .venv: maturin pandas pyarrow dask[distributed] tomli-w nbclient ipykernel"
  .venv/bin/python -m pip install -q --disable-pip-version-check maturin pandas pyarrow "dask[distributed]" tomli-w nbclient nbformat ipykernel
fi
# The biocosim wheel (abi3), with the cosim program inside (installed to .venv/bin),
# rebuilt and reinstalled when its sources changed: cargo knows whether the
# binaries are current; the wheel is reinstalled only when it differs from the
# one installed. BIOCOSIM_PROFILE=dev (what scripts/test.sh asks) builds it from
# the debug build that the tests build anyway (the master's crates are optimised
# in it too), instead of a release build of its own.
profile=${BIOCOSIM_PROFILE:-release}
if [ "$profile" = dev ]; then
  cargo build -q -p cosim
  cosim_bin=target/debug/cosim
  maturin_profile=()
else
  cargo build -q --release -p cosim
  cosim_bin=target/release/cosim
  maturin_profile=(--release)
fi
mkdir -p python/wheel-data/scripts
cmp -s "$cosim_bin" python/wheel-data/scripts/cosim || cp "$cosim_bin" python/wheel-data/scripts/cosim
# SOURCE_DATE_EPOCH: the same sources give the same wheel (its files' times).
export SOURCE_DATE_EPOCH=315532800
.venv/bin/maturin build -q "${maturin_profile[@]}" --manifest-path python/Cargo.toml -o target/wheels >/dev/null 2>&1 \
  || .venv/bin/maturin build "${maturin_profile[@]}" --manifest-path python/Cargo.toml -o target/wheels
wheel=$(ls -t target/wheels/biocosim-*.whl | head -1)
stamp=.venv/biocosim.wheel.sha256
sum=$(sha256sum "$wheel" | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$sum" ] || ! .venv/bin/python -c "import biocosim" >/dev/null 2>&1; then
  echo "setup: installing the biocosim wheel $(basename "$wheel") ($profile) into .venv"
  .venv/bin/python -m pip install -q --disable-pip-version-check --force-reinstall --no-deps "$wheel"
  echo "$sum" > "$stamp"
fi

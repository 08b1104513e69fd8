#!/usr/bin/env bash
# Installs the MuJoCo 3.17.0 shared library with a pkg-config file, so that a crate depending on
# sam builds and runs with no other setup (mujoco-rs finds `mujoco` 3.17.0 through pkg-config
# when MUJOCO_DYNAMIC_LINK_DIR is not set; the dynamic linker finds the library through the
# system's library path). Inside the sam repository nothing needs installing: its
# .cargo/config.toml points at third_party/mujoco.
#
#   sudo tools/install_mujoco.sh              # into /usr/local (lib/ and lib/pkgconfig/)
#   tools/install_mujoco.sh "$HOME/.local"    # without root; then also export
#       PKG_CONFIG_PATH="$HOME/.local/lib/pkgconfig" LD_LIBRARY_PATH="$HOME/.local/lib"
#
# The library comes from the cache the sam build fills (~/.cache/sam, or $XDG_CACHE_HOME/sam),
# or else from the official `mujoco==3.17.0` wheel on PyPI (python3 -m pip download); either way
# its size and SHA-256 are checked before anything is installed. Set SAM_MUJOCO_WHEEL to a wheel
# you downloaded to install offline. Running it again is harmless.
set -euo pipefail

prefix="${1:-/usr/local}"
lib_name="libmujoco.so.3.17.0"
lib_size=7252544
lib_sha256="23496b023ee80fb61ab71167e94bc649f9941710fde96b18bb8204fb332523ad"
python="${PYTHON:-python3}"

verified() {
  [ -f "$1" ] && [ "$(stat -c %s "$1")" = "$lib_size" ] \
    && [ "$(sha256sum "$1" | cut -d' ' -f1)" = "$lib_sha256" ]
}

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cache="${XDG_CACHE_HOME:-$HOME/.cache}/sam/$lib_name"
if verified "$cache"; then
  src="$cache"
else
  wheel="${SAM_MUJOCO_WHEEL:-}"
  if [ -z "$wheel" ]; then
    echo "fetching $lib_name from the PyPI wheel mujoco==3.17.0"
    "$python" -m pip download --quiet --no-deps --only-binary=:all: \
      --platform manylinux_2_28_x86_64 --python-version 3.11 --implementation cp --abi cp311 \
      --disable-pip-version-check --dest "$work" "mujoco==3.17.0"
    wheel="$(ls "$work"/*.whl)"
  fi
  "$python" - "$wheel" "$work/$lib_name" <<'EOF'
import sys, zipfile
with zipfile.ZipFile(sys.argv[1]) as z:
    open(sys.argv[2], "wb").write(z.read("mujoco/libmujoco.so.3.17.0"))
EOF
  src="$work/$lib_name"
  if ! verified "$src"; then
    echo "error: the library in $wheel is not the expected one (size or SHA-256 differ)" >&2
    exit 1
  fi
fi

libdir="$prefix/lib"
mkdir -p "$libdir/pkgconfig"
install -m 0755 "$src" "$libdir/$lib_name.tmp$$"
mv -f "$libdir/$lib_name.tmp$$" "$libdir/$lib_name"
ln -sfn "$lib_name" "$libdir/libmujoco.so"
cat > "$libdir/pkgconfig/mujoco.pc.tmp$$" <<EOF
prefix=$prefix
libdir=\${prefix}/lib

Name: mujoco
Description: MuJoCo physics engine (shared library, installed by sam's tools/install_mujoco.sh)
Version: 3.17.0
Libs: -L\${libdir} -lmujoco
Cflags:
EOF
mv -f "$libdir/pkgconfig/mujoco.pc.tmp$$" "$libdir/pkgconfig/mujoco.pc"
if [ "$(id -u)" = 0 ] && command -v ldconfig > /dev/null; then
  ldconfig
fi
echo "installed $libdir/$lib_name, $libdir/libmujoco.so and $libdir/pkgconfig/mujoco.pc"
if ! PKG_CONFIG_PATH="${PKG_CONFIG_PATH:-}" pkg-config --exact-version=3.17.0 mujoco 2> /dev/null; then
  echo "note: pkg-config does not find it from here: export PKG_CONFIG_PATH=$libdir/pkgconfig" \
    "(and LD_LIBRARY_PATH=$libdir for running)"
fi

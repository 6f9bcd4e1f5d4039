#!/usr/bin/env bash
# Cross-build the afdsc wheel for Linux aarch64 (e.g. NVIDIA Jetson) on an x86_64 Debian 12 host,
# then prove it imports and computes the same torques under qemu-user as the x86_64 build does.
#
# Runs as root and is idempotent: it installs what it needs, rebuilds the wheel, reuses the arm64
# root filesystem if it is already there. Environment knobs:
#   JOBS=1                  cargo parallelism (the build host is shared; default 1)
#   ZIG=1                   link with zig (pip ziglang) against glibc 2.17 and tag the wheel
#                           manylinux2014 instead of the host gcc cross linker (glibc 2.36 ->
#                           manylinux_2_34, which JetPack 5 / Ubuntu 20.04 with glibc 2.31 rejects)
#   SUITE=bookworm          Debian release of the arm64 test root (bullseye has glibc 2.31,
#                           the same as JetPack 5's Ubuntu 20.04)
#   CROSS_ROOT=<repo>/../cross-root/$SUITE-arm64   arm64 Debian root used for the qemu run (outside the repo)
#   ZIG_VENV=<repo>/../cross-root/zig-venv         venv holding maturin + ziglang when ZIG=1
#   MIRROR=<url>            Debian mirror for debootstrap (default: the one apt already uses)
#   HOST_PY=python3                 x86_64 Python with afdsc installed, for the comparison
#   SKIP_APT=1              do not run apt-get (packages already installed)
#
# Why no binfmt_misc: registering a binfmt handler changes the (shared) host kernel and
# /proc/sys/fs/binfmt_misc is not mounted in this container. Instead the static qemu binary is
# copied into the arm64 root and called explicitly: `chroot ROOT qemu-aarch64-static python3 ...`.
# That also means debootstrap's second stage (which runs arm64 maintainer scripts through dpkg)
# is not possible, so the downloaded .debs are unpacked with tar; of the maintainer scripts only
# the libblas/liblapack update-alternatives links matter for numpy, and those are recreated here.
set -euo pipefail

TARGET=aarch64-unknown-linux-gnu
JOBS=${JOBS:-1}
SUITE=${SUITE:-bookworm}
REPO=$(cd "$(dirname "$0")/.." && pwd)
CROSS_ROOT=${CROSS_ROOT:-$(dirname "$REPO")/cross-root/$SUITE-arm64}
ZIG_VENV=${ZIG_VENV:-$(dirname "$REPO")/cross-root/zig-venv}
HOST_PY=${HOST_PY:-python3}
OUT=$REPO/dist/aarch64

log() { printf '\n==> %s\n' "$*"; }

if [[ $(id -u) -ne 0 ]]; then
    echo "run as root (apt-get, debootstrap and chroot need it)" >&2
    exit 1
fi
case "$CROSS_ROOT" in
    "$REPO"|"$REPO"/*) echo "CROSS_ROOT must be outside the repository" >&2; exit 1 ;;
esac

# --- Debian mirror: the URL apt already reaches, first non-security "debian" entry ---------------
if [[ -z ${MIRROR:-} ]]; then
    MIRROR=$(
        {
            grep -hE '^[[:space:]]*URIs:' /etc/apt/sources.list.d/*.sources 2>/dev/null | awk '{print $2}'
            grep -hE '^[[:space:]]*deb[[:space:]]' /etc/apt/sources.list /etc/apt/sources.list.d/*.list 2>/dev/null \
                | sed -E 's/\[[^]]*\]//' | awk '{print $2}'
        } | grep -E '/debian/?$' | grep -v security | head -n1
    ) || true
fi
MIRROR=${MIRROR:-http://deb.debian.org/debian}
log "Debian mirror: $MIRROR"

# --- 1. host tools ----------------------------------------------------------------------------
if [[ -z ${SKIP_APT:-} ]]; then
    log "apt-get update + install cross toolchain, qemu-user-static, debootstrap"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -q
    apt-get install -y -q --no-install-recommends \
        gcc-aarch64-linux-gnu libc6-dev-arm64-cross binutils-aarch64-linux-gnu \
        qemu-user-static debootstrap debian-archive-keyring file ca-certificates
fi

log "Rust std for $TARGET"
rustup target add "$TARGET"

MATURIN_ARGS=()
if [[ -n ${ZIG:-} ]]; then
    # maturin 1.16 drives zig 0.15 fine; keep zig below 0.16 until that is checked.
    if [[ ! -x $ZIG_VENV/bin/maturin || ! -x $ZIG_VENV/bin/python-zig ]]; then
        log "venv $ZIG_VENV with maturin + ziglang (pip)"
        python3 -m venv "$ZIG_VENV"
        "$ZIG_VENV/bin/pip" install --quiet 'maturin>=1.7,<2' 'ziglang<0.16'
    fi
    export PATH=$ZIG_VENV/bin:$PATH
    MATURIN_ARGS=(--zig --compatibility manylinux2014)
elif ! command -v maturin >/dev/null 2>&1; then
    log "installing maturin (pip)"
    python3 -m pip install --quiet 'maturin>=1.7,<2'
fi

# --- 2. cross build ---------------------------------------------------------------------------
log "maturin build --release --target $TARGET ${MATURIN_ARGS[*]} (jobs=$JOBS)"
rm -f "$OUT"/afdsc-*.whl
if [[ -z ${ZIG:-} ]]; then
    export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc
    export CC_aarch64_unknown_linux_gnu=aarch64-linux-gnu-gcc     # for any cc-crate C code
    export AR_aarch64_unknown_linux_gnu=aarch64-linux-gnu-ar
else
    # maturin --zig sets its own zig linker wrapper; a gcc linker from the environment would
    # override it and the wheel would again need glibc 2.34.
    unset CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER CC_aarch64_unknown_linux_gnu AR_aarch64_unknown_linux_gnu
fi
export CARGO_BUILD_JOBS=$JOBS
( cd "$REPO" && nice -n 10 maturin build --release --locked --target "$TARGET" "${MATURIN_ARGS[@]}" --out "$OUT" )
WHEEL=$(ls -1 "$OUT"/afdsc-*.whl | head -n1)
[[ -f $WHEEL ]] || { echo "no wheel produced" >&2; exit 1; }
log "wheel: $WHEEL"

# --- 3. arm64 Debian root with python3 + numpy ------------------------------------------------
have_root() {
    [[ -x $CROSS_ROOT/usr/bin/python3 && -d $CROSS_ROOT/usr/lib/python3/dist-packages/numpy \
        && -d $CROSS_ROOT/usr/lib/python3/dist-packages/pip \
        && -e $CROSS_ROOT/usr/lib/aarch64-linux-gnu/libblas.so.3 && -L $CROSS_ROOT/lib ]]
}
if ! have_root; then
    log "debootstrap --foreign arm64 $SUITE into $CROSS_ROOT"
    rm -rf "$CROSS_ROOT"
    mkdir -p "$CROSS_ROOT"
    debootstrap --arch=arm64 --foreign --variant=minbase \
        --include=python3,python3-numpy,python3-pip "$SUITE" "$CROSS_ROOT" "$MIRROR"
    # The first stage unpacked only the base system; unpack every downloaded .deb (python3, numpy
    # and their libraries). --keep-directory-symlink keeps debootstrap's merged-/usr symlinks
    # (/bin -> usr/bin, /lib -> usr/lib); plain `dpkg-deb -x` would replace them with directories.
    for deb in "$CROSS_ROOT"/var/cache/apt/archives/*.deb; do
        dpkg-deb --fsys-tarfile "$deb" | tar -x --keep-directory-symlink -C "$CROSS_ROOT"
    done
    # What libblas3/liblapack3's postinst would do with update-alternatives: numpy links
    # libblas.so.3 / liblapack.so.3, which Debian provides only as alternatives in blas/, lapack/.
    multi=$CROSS_ROOT/usr/lib/aarch64-linux-gnu
    for lib in "$multi"/blas/*.so.3 "$multi"/lapack/*.so.3; do
        [[ -e $lib && ! -e $multi/$(basename "$lib") ]] || continue
        ln -s "$(basename "$(dirname "$lib")")/$(basename "$lib")" "$multi/$(basename "$lib")"
    done
    have_root || { echo "arm64 root has no python3/numpy/pip after unpacking" >&2; exit 1; }
else
    log "reusing arm64 root $CROSS_ROOT"
fi
install -m 0755 "$(command -v qemu-aarch64-static)" "$CROSS_ROOT/usr/bin/qemu-aarch64-static"
# Clean environment: the host's PIP_*/PYTHON* settings must not leak into the target Python.
run_arm() {
    env -i PATH=/usr/local/bin:/usr/bin:/bin HOME=/root LANG=C.UTF-8 PIP_ROOT_USER_ACTION=ignore \
        "$(command -v chroot)" "$CROSS_ROOT" /usr/bin/qemu-aarch64-static /usr/bin/python3 "$@"
}

# --- 4. install the wheel with the target's own pip (under qemu), so its tag check applies -----
# --target sidesteps Debian's externally-managed guard (bookworm) and keeps /usr/lib untouched.
PYVER=$(ls -1d "$CROSS_ROOT"/usr/lib/python3.[0-9]* | head -n1 | xargs basename)
SITE_IN=/usr/local/lib/$PYVER/dist-packages
SITE=$CROSS_ROOT$SITE_IN
log "pip install (aarch64 pip, qemu) into $SITE_IN"
mkdir -p "$SITE" "$CROSS_ROOT/tmp/wheels"
rm -rf "$SITE"/afdsc "$SITE"/afdsc-*.dist-info "$CROSS_ROOT"/tmp/wheels/*.whl
cp "$WHEEL" "$CROSS_ROOT/tmp/wheels/"
run_arm -m pip install --no-deps --no-index --disable-pip-version-check --no-cache-dir \
    --upgrade --target "$SITE_IN" "/tmp/wheels/$(basename "$WHEEL")"
SO=$(ls -1 "$SITE"/afdsc/_core*.so | head -n1)
FILE_OUT=$(file -b "$SO")
echo "file: $FILE_OUT"
grep -q 'ARM aarch64' <<<"$FILE_OUT" || { echo "extension is not ARM aarch64" >&2; exit 1; }
GLIBC_MAX=$(aarch64-linux-gnu-objdump -T "$SO" | grep -o 'GLIBC_[0-9.]*' | sort -uV | tail -n1)

# --- 5. run under qemu, compare with x86_64 ----------------------------------------------------
CALL='import afdsc; c = afdsc.Controller(); print(c.step([0.05,-0.05,0.05],[0,0],[0,0,0],[0.1,0,0]))'
FULL='import afdsc, platform; c = afdsc.Controller(); t = c.step([0.05,-0.05,0.05],[0,0],[0,0,0],[0.1,0,0]); print(platform.machine(), afdsc.__version__, [float(x) for x in t])'

log "aarch64 (qemu-user, chroot $CROSS_ROOT, Debian $SUITE, $(run_arm -c 'import os; print(os.confstr("CS_GNU_LIBC_VERSION"))'))"
ARM_OUT=$(run_arm -c "$CALL")
ARM_FULL=$(run_arm -c "$FULL")
echo "$ARM_OUT"; echo "$ARM_FULL"

log "x86_64 ($HOST_PY)"
X86_OUT=$("$HOST_PY" -c "$CALL")
X86_FULL=$("$HOST_PY" -c "$FULL")
echo "$X86_OUT"; echo "$X86_FULL"

MATCH=$("$HOST_PY" - "$ARM_FULL" "$X86_FULL" <<'EOF'
import ast, sys
a = ast.literal_eval(sys.argv[1].split(" ", 2)[2])
b = ast.literal_eval(sys.argv[2].split(" ", 2)[2])
if a == b:
    print("identical (bit-for-bit)")
elif len(a) == len(b) and all(abs(x - y) <= 1e-12 * max(1.0, abs(y)) for x, y in zip(a, b)):
    print("equal within 1e-12 (max diff %.3g)" % max(abs(x - y) for x, y in zip(a, b)))
else:
    print("MISMATCH")
EOF
)

log "summary"
cat <<EOF
wheel        : $(basename "$WHEEL")
size         : $(stat -c %s "$WHEEL") bytes
file (.so)   : $FILE_OUT
max GLIBC    : $GLIBC_MAX (symbol versions the .so needs)
test root    : Debian $SUITE arm64, $CROSS_ROOT
aarch64 qemu : $ARM_OUT
x86_64       : $X86_OUT
comparison   : $MATCH
EOF
[[ $MATCH != MISMATCH ]]

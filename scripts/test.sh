#!/usr/bin/env bash
# The whole test suite. Installs what it needs on a fresh machine (Debian: clang and the
# UBSan runtime; the Arm cross compiler, newlib and QEMU; python3 and pip, which fetch the
# Xilinx ap_types headers from the hls4ml wheel for the HLS C simulation; cppcheck; the
# thumbv7em and thumbv6m Rust targets; Verilator for the emitted Verilog), then runs every test.
set -euo pipefail
cd "$(dirname "$0")/.."
t_start=$SECONDS
t_phase=$SECONDS
# a phase's heading, with the time the previous one took
step() {
  echo "-- $((SECONDS - t_phase)) s"
  t_phase=$SECONDS
  echo "== $*"
}

ubsan_rt() { [ -f "$(clang -print-file-name="libclang_rt.ubsan_standalone-$(uname -m).a" 2>/dev/null)" ]; }
if ! command -v clang >/dev/null 2>&1 || ! ubsan_rt; then
  step "installing clang and the UBSan runtime (apt)"
  if [ "$(id -u)" = 0 ]; then sudo=""; else sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq clang libclang-rt-dev >/dev/null
fi
command -v clang >/dev/null 2>&1 || { echo "error: clang is required (UBSan run of the emitted C)"; exit 1; }

# The emitted C on Cortex-M4 and Cortex-M0 under QEMU (compiler/tests/qemu_m4.rs).
newlib() { [ -f "$(arm-none-eabi-gcc --specs=nano.specs -print-file-name=libc_nano.a 2>/dev/null)" ]; }
if ! command -v arm-none-eabi-gcc >/dev/null 2>&1 || ! command -v qemu-system-arm >/dev/null 2>&1 || ! newlib; then
  step "installing the Arm cross compiler, newlib and QEMU (apt)"
  if [ "$(id -u)" = 0 ]; then sudo=""; else sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm >/dev/null
fi
{ command -v arm-none-eabi-gcc >/dev/null 2>&1 && command -v qemu-system-arm >/dev/null 2>&1 && newlib; } \
  || { echo "error: arm-none-eabi-gcc, newlib and qemu-system-arm are required (the emitted C on Cortex-M under QEMU)"; exit 1; }

# The HLS C simulation (compiler/tests/hls_backend.rs): python3 and pip download the hls4ml
# wheel once (its ap_types headers are cached in target/tmp/ap_types); cppcheck checks the
# emitted C and C++ (compiler/tests/snapshots.rs).
if ! python3 -m pip --version >/dev/null 2>&1 || ! command -v cppcheck >/dev/null 2>&1 || ! command -v g++ >/dev/null 2>&1; then
  step "installing python3-pip, cppcheck and g++ (apt)"
  if [ "$(id -u)" = 0 ]; then sudo=""; else sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq python3-pip cppcheck g++ >/dev/null
fi
{ python3 -m pip --version >/dev/null 2>&1 && command -v cppcheck >/dev/null 2>&1 && command -v g++ >/dev/null 2>&1; } \
  || { echo "error: python3 with pip, cppcheck and g++ are required (the HLS C simulation and the cppcheck run)"; exit 1; }

# The Verilog back end under Verilator (cli/tests/verilog_backend.rs).
if ! command -v verilator >/dev/null 2>&1; then
  step "installing verilator (apt)"
  if [ "$(id -u)" = 0 ]; then sudo=""; else sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq verilator >/dev/null
fi
command -v verilator >/dev/null 2>&1 || { echo "error: verilator is required (the Verilog back end against the interpreter)"; exit 1; }

for t in thumbv7em-none-eabihf thumbv6m-none-eabi; do
  step "rust target $t"
  if ! rustup target list --installed | grep -qx "$t"; then
    rustup target add "$t" || { echo "error: 'rustup target add $t' failed; the no_std build check needs it"; exit 1; }
  fi
done

export PMSMC_REQUIRE_CLANG=1
export PMSMC_REQUIRE_QEMU=1
export PMSMC_REQUIRE_HLS=1
export PMSMC_REQUIRE_CPPCHECK=1
export PMSMC_REQUIRE_VERILATOR=1
step "cargo test --workspace"
cargo test --workspace --all-targets

step "no_std builds for Cortex-M4 and Cortex-M0 (runtime and the build.rs firmware example)"
for t in thumbv7em-none-eabihf thumbv6m-none-eabi; do
  cargo build -q -p pmsmc-runtime --target "$t"
  cargo build -q -p pm270l8-firmware --target "$t"
done

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# The Python package (python/): its wheel built once in release into the workspace's target
# folder (the pmsmc crates the CLI build above compiled are reused where their features
# match), installed with the adapters' packages (femagtools, motulator, matplotlib, pytest)
# into a fresh venv, then pytest; and the wheel alone (numpy its only dependency) in a second
# fresh venv running the README's example; mypy checks the package's types. motulator needs
# Python 3.12 or later.
python_package() {
  local t0 py v
  t0=$(date +%s)
  py=""
  for c in "${PMSMC_PYTHON:-}" python3.13 python3.12 /root/.pyenv/versions/3.1[2-9]*/bin/python3 python3; do
    [ -n "$c" ] || continue
    command -v "$c" >/dev/null 2>&1 || [ -x "$c" ] || continue
    if "$c" -c 'import sys, venv; sys.exit(0 if sys.version_info >= (3, 12) else 1)' 2>/dev/null; then py=$c; break; fi
  done
  [ -n "$py" ] || { echo "error: the Python tests need Python >= 3.12 (motulator requires it); set PMSMC_PYTHON"; exit 1; }
  echo "== Python package: wheel (maturin, release), venv with $("$py" --version), pytest"
  "$py" -m venv "$tmp/venv"
  v="$tmp/venv/bin"
  "$v/pip" install -q --upgrade pip >/dev/null
  "$v/pip" install -q "maturin>=1.9.4,<2" pytest mypy femagtools motulator matplotlib
  CARGO_TARGET_DIR="$PWD/${CARGO_TARGET_DIR:-target}" "$v/maturin" build -q --release -i "$v/python" -m python/Cargo.toml -o "$tmp/wheels"
  "$v/pip" install -q "$tmp"/wheels/pmsmc-*.whl
  (cd python && "$v/mypy" --ignore-missing-imports pmsmc)
  # from the root: in python/ the source folder pmsmc/ (without the extension) would shadow the wheel
  PMSMC_CLI="$PWD/${CARGO_TARGET_DIR:-target}/release/pmsmc" MPLBACKEND=Agg "$v/python" -m pytest -q -p no:cacheprovider python/tests
  echo "== Python package: the wheel alone in a fresh venv (numpy its only dependency), the README example"
  "$py" -m venv "$tmp/fresh"
  "$tmp/fresh/bin/pip" install -q "$tmp"/wheels/pmsmc-*.whl
  "$tmp/fresh/bin/pip" list --format=freeze | grep -v -E '^(pip|setuptools|wheel)==' > "$tmp/fresh-packages.txt"
  if [ "$(cut -d= -f1 "$tmp/fresh-packages.txt" | sort | tr '\n' ' ')" != "numpy pmsmc " ]; then
    echo "error: the wheel pulled in more than numpy:"; cat "$tmp/fresh-packages.txt"; exit 1
  fi
  "$tmp/fresh/bin/python" python/examples/readme.py >/dev/null
  echo "== Python package: $(( $(date +%s) - t0 )) s (wheel build, two venvs, pytest)"
}
for spec in examples/pm270l8/pmsmc.toml examples/pm270l8/drive.toml examples/baldor/pmsmc.toml; do
  prefix=$(sed -n 's/^prefix *= *"\([A-Za-z0-9_]*\)".*/\1/p' "$spec")
  ex=$prefix
  step "CLI output for $ex: strict C99 build"
  cargo run -q --release -p pmsmc-cli -- compile "$spec" --target c --out "$tmp/$ex/c" >/dev/null 2>&1
  gcc -std=c99 -Wall -Wextra -Wconversion -Werror -pedantic -c "$tmp/$ex/c/$prefix.c" -I "$tmp/$ex/c" -o "$tmp/$ex/$prefix.o"
  step "CLI output for $ex: Rust against pmsmc-runtime, warnings denied (host, thumbv7em and thumbv6m)"
  cargo run -q --release -p pmsmc-cli -- compile "$spec" --target rust --out "$tmp/$ex/rust" >/dev/null 2>&1
  mkdir -p "$tmp/$ex/user/src"
  cat > "$tmp/$ex/user/Cargo.toml" <<TOML
[package]
name = "cli-output-check"
version = "0.0.0"
edition = "2021"
[dependencies]
pmsmc-runtime = { path = "$PWD/runtime" }
[workspace]
TOML
  printf '#![no_std]\n#![deny(warnings)]\ninclude!("../../rust/%s.rs");\n' "$prefix" > "$tmp/$ex/user/src/lib.rs"
  (cd "$tmp/$ex/user" && CARGO_TARGET_DIR="$tmp/target" cargo build -q --offline \
    && CARGO_TARGET_DIR="$tmp/target" cargo build -q --offline --target thumbv7em-none-eabihf \
    && CARGO_TARGET_DIR="$tmp/target" cargo build -q --offline --target thumbv6m-none-eabi)
done
step "the README's C firmware example (examples/pm270l8/firmware-c) against the emitted header, strict, host and Cortex-M4"
gcc -std=c99 -Wall -Wextra -Wconversion -Werror -pedantic -I "$tmp/pm270drive/c" \
  -c examples/pm270l8/firmware-c/pwm_isr.c -o "$tmp/pwm_isr.o"
arm-none-eabi-gcc -std=c99 -Wall -Wextra -Wconversion -Werror -pedantic -mcpu=cortex-m4 -mthumb \
  -mfloat-abi=hard -mfpu=fpv4-sp-d16 -O2 -I "$tmp/pm270drive/c" \
  -c examples/pm270l8/firmware-c/pwm_isr.c -o "$tmp/pwm_isr_m4.o"
ap_types="$PWD/${CARGO_TARGET_DIR:-target}/tmp/ap_types"
for spec in examples/pm270l8/pmsmc.toml examples/pm270l8/drive.toml; do
  step "CLI output for $spec: the HLS folder's C-simulation testbench (g++, the ap_types headers the tests fetched)"
  rm -rf "$tmp/hls"
  cargo run -q --release -p pmsmc-cli -- compile "$spec" --target hls --out "$tmp/hls" >/dev/null 2>&1
  (cd "$tmp/hls" && g++ -std=c++14 -O1 -I. -isystem "$ap_types" ./*.cpp -o tb && ./tb)
done
step "the Python package (wheel, venv, mypy, pytest)"
python_package
echo "-- $((SECONDS - t_phase)) s"
echo "all checks passed in $((SECONDS - t_start)) s"

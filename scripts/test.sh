#!/usr/bin/env bash
# The whole test suite. Installs what it needs on a fresh machine (Debian: clang and the
# UBSan runtime; the Arm cross compiler, newlib and QEMU; the thumbv7em Rust target), then
# runs every test.
set -euo pipefail
cd "$(dirname "$0")/.."

ubsan_rt() { [ -f "$(clang -print-file-name="libclang_rt.ubsan_standalone-$(uname -m).a" 2>/dev/null)" ]; }
if ! command -v clang >/dev/null 2>&1 || ! ubsan_rt; then
  echo "== installing clang and the UBSan runtime (apt)"
  if [ "$(id -u)" = 0 ]; then sudo=""; else sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq clang libclang-rt-dev >/dev/null
fi
command -v clang >/dev/null 2>&1 || { echo "error: clang is required (UBSan run of the emitted C)"; exit 1; }

# The emitted C on Cortex-M4 and Cortex-M0 under QEMU (compiler/tests/qemu_m4.rs).
newlib() { [ -f "$(arm-none-eabi-gcc --specs=nano.specs -print-file-name=libc_nano.a 2>/dev/null)" ]; }
if ! command -v arm-none-eabi-gcc >/dev/null 2>&1 || ! command -v qemu-system-arm >/dev/null 2>&1 || ! newlib; then
  echo "== installing the Arm cross compiler, newlib and QEMU (apt)"
  if [ "$(id -u)" = 0 ]; then sudo=""; else sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm >/dev/null
fi
{ command -v arm-none-eabi-gcc >/dev/null 2>&1 && command -v qemu-system-arm >/dev/null 2>&1 && newlib; } \
  || { echo "error: arm-none-eabi-gcc, newlib and qemu-system-arm are required (the emitted C on Cortex-M under QEMU)"; exit 1; }

echo "== rust target thumbv7em-none-eabihf"
if ! rustup target list --installed | grep -qx thumbv7em-none-eabihf; then
  rustup target add thumbv7em-none-eabihf || { echo "error: 'rustup target add thumbv7em-none-eabihf' failed; the no_std build check needs it"; exit 1; }
fi

export PMSMC_REQUIRE_CLANG=1
export PMSMC_REQUIRE_QEMU=1
echo "== cargo test --workspace"
cargo test --workspace --all-targets

echo "== no_std builds for Cortex-M4 (runtime and the build.rs firmware example)"
cargo build -q -p pmsmc-runtime --target thumbv7em-none-eabihf
cargo build -q -p pm270l8-firmware --target thumbv7em-none-eabihf

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for ex in pm270l8 baldor; do
  spec=examples/$ex/pmsmc.toml
  prefix=$(sed -n 's/^prefix *= *"\([A-Za-z0-9_]*\)".*/\1/p' "$spec")
  echo "== CLI output for $ex: strict C99 build"
  cargo run -q --release -p pmsmc -- compile "$spec" --target c --out "$tmp/$ex/c" >/dev/null 2>&1
  gcc -std=c99 -Wall -Wextra -Wconversion -Werror -pedantic -c "$tmp/$ex/c/$prefix.c" -I "$tmp/$ex/c" -o "$tmp/$ex/$prefix.o"
  echo "== CLI output for $ex: Rust against pmsmc-runtime, warnings denied (host and thumbv7em)"
  cargo run -q --release -p pmsmc -- compile "$spec" --target rust --out "$tmp/$ex/rust" >/dev/null 2>&1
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
    && CARGO_TARGET_DIR="$tmp/target" cargo build -q --offline --target thumbv7em-none-eabihf)
done
echo "all checks passed"

#!/usr/bin/env bash
# What a firmware crate pays to build its controller through pmsmc: a new out-of-tree crate
# with the README's Cargo.toml lines (pmsmc as a build dependency, pmsmc-runtime), a build.rs
# that compiles examples/pm270l8/pmsmc.toml, built cold (an empty target folder) for the host
# and for thumbv7em-none-eabihf. Prints the crates compiled and the wall time of each build.
# Usage: scripts/firmware-deps.sh [REPO]   (REPO: a pmsmc checkout, default this one; the
# build-dependency takes default features off where the checkout has the `mat` feature)
set -euo pipefail
repo=$(cd "${1:-$(dirname "$0")/..}" && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/fw/src"
if grep -q '^mat = ' "$repo/compiler/Cargo.toml"; then
  build_dep="pmsmc = { path = \"$repo/compiler\", default-features = false }"
else
  build_dep="pmsmc = { path = \"$repo/compiler\" }"
fi
cat > "$tmp/fw/Cargo.toml" <<TOML
[package]
name = "fw"
version = "0.1.0"
edition = "2021"

[dependencies]
pmsmc-runtime = { path = "$repo/runtime" }

[build-dependencies]
$build_dep

[workspace]
TOML
cat > "$tmp/fw/build.rs" <<RS
fn main() {
    if let Err(e) = pmsmc::Build::new("$repo/examples/pm270l8/pmsmc.toml").compile() {
        eprintln!("{e}");
        std::process::exit(1);
    }
}
RS
printf '#![no_std]\ninclude!(concat!(env!("OUT_DIR"), "/pm270.rs"));\n' > "$tmp/fw/src/lib.rs"
for target in host thumbv7em-none-eabihf; do
  args=()
  [ "$target" = host ] || args=(--target "$target")
  t0=$(date +%s.%N)
  (cd "$tmp/fw" && CARGO_TARGET_DIR="$tmp/target-$target" cargo build --offline "${args[@]}" 2>"$tmp/log-$target") \
    || { cat "$tmp/log-$target"; exit 1; }
  t1=$(date +%s.%N)
  n=$(grep -c '^ *Compiling ' "$tmp/log-$target")
  printf 'firmware crate, %s: %d crates compiled (the crate itself included), %.1f s cold\n' \
    "$target" "$n" "$(echo "$t1 - $t0" | bc)"
done

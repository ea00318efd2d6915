#!/usr/bin/env bash
# Every test of the project, from a fresh Debian machine with rustup:
# installs what the suites need, then formatting, lints (host and target),
# the workspace tests (which include the emulated Cortex-M7/M4F runs) and
# a build of the benchmarks.
set -euo pipefail
cd "$(dirname "$0")/.."

say() { printf '\n== %s\n' "$*"; }

as_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }

say "toolchain components and the thumbv7em-none-eabihf target"
rustup component add clippy rustfmt >/dev/null 2>&1 || true
rustup target list --installed | grep -qx thumbv7em-none-eabihf || rustup target add thumbv7em-none-eabihf

missing=()
command -v qemu-system-arm >/dev/null || missing+=(qemu-system-arm)
command -v arm-none-eabi-size >/dev/null || missing+=(binutils-arm-none-eabi)
# libclang: the rust-fmi importer behind sim-host's fmu-link feature generates its bindings with bindgen.
ls /usr/lib/llvm-*/lib/libclang.so >/dev/null 2>&1 || missing+=(libclang-dev)
if [ ${#missing[@]} -gt 0 ]; then
  say "Debian packages: ${missing[*]}"
  as_root apt-get update -qq
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
fi

if ! python3 -c "import oem, ccsds_ndm, numpy, scipy, pandas, pyarrow, matplotlib, fmpy; assert fmpy.__version__ == '0.3.32'" 2>/dev/null; then
  say "Python packages: oem, ccsds-ndm (OEM readers), numpy, scipy (reference statistics), pandas, pyarrow, matplotlib (campaign figures), fmpy 0.3.32 (FMU validation)"
  python3 -m pip install --quiet --disable-pip-version-check oem ccsds-ndm numpy scipy pandas pyarrow matplotlib fmpy==0.3.32
fi

say "format"
cargo fmt --all --check
(cd tests/firmware && cargo fmt --check)

say "lints (host, all targets; flight code denies unwrap/expect/panic/indexing)"
cargo clippy --workspace --all-targets --locked -- -D warnings
say "lints (sim-host with the SPICE ephemeris and FMU link features)"
cargo clippy -p sim-host --features spice,fmu-link --all-targets --locked -- -D warnings
say "lints (firmware, thumbv7em-none-eabihf)"
(cd tests/firmware && cargo clippy --release --locked -- -D warnings)
say "guidance-core builds for the target without test fixtures"
cargo build -p guidance-core --release --locked --target thumbv7em-none-eabihf

say "the FMUs (cargo fmu), then fmpy validate on them"
cargo fmu
fmpy validate target/fmu/guidance_executive-fmi2.fmu
fmpy validate target/fmu/guidance_executive-fmi3.fmu

say "tests (host, then the emulated targets)"
# --nocapture shows the figures the target runs print (instructions,
# stack, flash per entry point and CPU).
cargo test --workspace --locked -- --nocapture
# A campaign through the FMI 3.0 FMU equals the in-process one.
cargo test -p sim-host --features fmu-link --locked --test fmu_link
# Compares with the user's kernels when SIM_HOST_SPK names them; says so otherwise.
cargo test -p sim-host --features spice --locked --test spice -- --nocapture

say "benchmarks compile"
cargo bench --workspace --locked --no-run -q
cargo bench -p sim-host --features fmu-link --locked --no-run -q

say "all tests passed"

#!/usr/bin/env bash
# Installs what building and testing clutch-fmu needs on a fresh Debian machine that has Rust
# (rustup) and Python 3: Debian packages, the Cortex-M4F Rust target. The Python venv (.venv, from
# tests/python/requirements.txt, with the project's Python package python/clutchsim installed in
# editable mode) is made by `cargo xtask` itself when first needed.
# Idempotent: installs only what is missing.
set -euo pipefail

SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi

packages=()
# libclang-dev: the `fmi` importer crate used by the Rust tests runs bindgen.
dpkg -s libclang-dev >/dev/null 2>&1 || packages+=(libclang-dev)
# llvm: llvm-objdump / llvm-nm for the controller's panic-freedom check.
command -v llvm-objdump >/dev/null 2>&1 && command -v llvm-nm >/dev/null 2>&1 || packages+=(llvm)
# qemu-system-arm: runs the ECU firmware (Cortex-M4, mps2-an386) for the processor-in-the-loop test.
command -v qemu-system-arm >/dev/null 2>&1 || packages+=(qemu-system-arm)
# mingw-w64 and wine: the win64 DLLs in the FMUs, and running them to compare with linux64.
command -v x86_64-w64-mingw32-gcc >/dev/null 2>&1 || packages+=(gcc-mingw-w64-x86-64)
command -v wine64 >/dev/null 2>&1 || command -v wine >/dev/null 2>&1 || packages+=(wine64)
# valgrind: memcheck of the bad-input harness and of an fmpy co-simulation.
command -v valgrind >/dev/null 2>&1 || packages+=(valgrind)
# libtbb12: the Ecos engine of the ecospy wheel (an SSP master of tests/python/test_ssp.py) links it.
dpkg -s libtbb12 >/dev/null 2>&1 || packages+=(libtbb12)
# python3-venv: the test venv.
python3 -c "import ensurepip" >/dev/null 2>&1 || packages+=(python3-venv)

if [ ${#packages[@]} -gt 0 ]; then
    echo "setup: installing ${packages[*]}"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${packages[@]}" >/dev/null
fi

for target in thumbv7em-none-eabihf x86_64-pc-windows-gnu; do
    if ! rustup target list --installed | grep -qx "$target"; then
        echo "setup: adding the $target Rust target"
        rustup target add "$target"
    fi
done
echo "setup: done"

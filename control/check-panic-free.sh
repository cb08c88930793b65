#!/usr/bin/env bash
# Prove that Controller::step (and Controller::new, Controller::with_eps_table), in f32 and in f64,
# cannot reach panic machinery on the MCU.
#
# What it checks, precisely:
#  1. Builds clutch-control for thumbv7em-none-eabihf in release.
#  2. Disassembles every object of the clutch-control rlib and of the libm rlib with their
#     relocations (llvm-objdump -dr), builds the call/reference graph between symbols
#     (rustc puts every function in its own section, so each relocation belongs to one
#     function), and walks it from the monomorphic entry points `clutch_control::instances::
#     {step,new,with_eps_table}_{f32,f64}` (generic code has machine code only where instantiated).
#     Fails if any reachable symbol is panic machinery (core::panicking::*, panic_bounds_check,
#     unwrap_failed, expect_failed, slice index failures, assert_failed, panic_fmt,
#     core::fmt::*, core::result::unwrap_failed, ...).
#  3. Also fails if the clutch-control objects reference such a symbol at all (nm -u), so no
#     panic path exists anywhere in the crate (the Display impl of ConfigError only uses
#     Formatter::write_str, which is not a panic path; core::fmt is allowed only there: the
#     whole-crate check ignores `core::fmt::Formatter::write_str`).
#
# `--self-test` copies the crate to a temp dir, injects an indexing panic into step and
# checks that this script then FAILS (so the check is known to catch panics).
# Exit status: 0 = panic-free, non-zero otherwise.
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
TARGET=thumbv7em-none-eabihf
OBJDUMP="${OBJDUMP:-$(command -v llvm-objdump || true)}"
NM="${NM:-$(command -v llvm-nm || true)}"
[ -n "$OBJDUMP" ] && [ -n "$NM" ] || { echo "need llvm-objdump and llvm-nm" >&2; exit 2; }

if [ "${1:-}" = "--self-test" ]; then
    TMP="$(mktemp -d)"
    trap 'rm -rf "$TMP"' EXIT
    mkdir -p "$TMP/control"
    cp -r "$HERE/src" "$HERE/check-panic-free.sh" "$TMP/control/"
    cp "$HERE/../Cargo.lock" "$TMP/control/" 2>/dev/null || true
    cat > "$TMP/control/Cargo.toml" <<TOML
[package]
name = "clutch-control"
version = "0.1.0"
edition = "2021"
[dependencies]
libm = "0.2"
nalgebra = { version = "0.33", default-features = false, features = ["libm-force"] }
[workspace]
TOML
    # Inject an indexing panic at the start of step.
    python3 - "$TMP/control/src" <<'PY'
import sys
src = sys.argv[1]
p = src + "/controller.rs"
s = open(p).read()
needle = "        let fault = st.faults.check("
assert needle in s, "the injection point moved: update check-panic-free.sh --self-test"
s = s.replace(needle, "        let arr = [1.0f64, 2.0, 3.0];\n        let _inj = arr[(m.age as usize) % 7];\n" + needle, 1)
open(p, "w").write(s)
p = src + "/lib.rs"
s = open(p).read()
s = s.replace("#![deny(clippy::unwrap_used", "#![allow(clippy::indexing_slicing)]\n#![deny(clippy::unwrap_used", 1)
open(p, "w").write(s)
PY
    if CARGO_TARGET_DIR="$TMP/target" bash "$TMP/control/check-panic-free.sh" --manifest "$TMP/control/Cargo.toml" >"$TMP/log" 2>&1; then
        cat "$TMP/log"; echo "SELF-TEST FAILED: injected indexing panic was not detected" >&2; exit 1
    fi
    grep -E "REACHABLE|panic" "$TMP/log" | head -5
    echo "self-test OK: injected indexing panic detected"
    exit 0
fi

MANIFEST="$HERE/Cargo.toml"
if [ "${1:-}" = "--manifest" ]; then MANIFEST="$2"; fi
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HERE/../target/h-control}"
cargo build --manifest-path "$MANIFEST" -p clutch-control --target "$TARGET" --release --quiet
DEPS="$CARGO_TARGET_DIR/$TARGET/release/deps"
CC_RLIB="$(ls -t "$DEPS"/libclutch_control-*.rlib | head -1)"
LIBM_RLIB="$(ls -t "$DEPS"/liblibm-*.rlib | head -1)"
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
mkdir -p "$WORK/cc" "$WORK/libm"
(cd "$WORK/cc" && ar x "$CC_RLIB")
(cd "$WORK/libm" && ar x "$LIBM_RLIB")
for o in "$WORK"/cc/*.o "$WORK"/libm/*.o; do "$OBJDUMP" -dr --no-show-raw-insn "$o"; done > "$WORK/dis.txt"
"$NM" -u "$WORK"/cc/*.o 2>/dev/null | awk 'NF>=2{print $NF}' | sort -u > "$WORK/undef.txt"

python3 - "$WORK/dis.txt" "$WORK/undef.txt" <<'PY'
import re, subprocess, sys
dis, undef = sys.argv[1], sys.argv[2]
BAD = re.compile(r"panic|unwrap_failed|expect_failed|slice_(start_|end_)?index|index_order_fail|"
                 r"str_index_overflow|assert_failed|begin_panic|core3fmt|core\.\.fmt|rust_begin_unwind")
graph, cur = {}, None
sym_re = re.compile(r"^[0-9a-f]+ <([^$].*)>:$")   # skip ARM mapping symbols ($t, $d)
rel_re = re.compile(r"R_ARM_\w+\s+(\S+)")
for line in open(dis, errors="replace"):
    line = line.rstrip()
    if re.match(r"^[0-9a-f]+ <\$", line):
        continue
    m = sym_re.match(line)
    if m:
        cur = m.group(1); graph.setdefault(cur, set()); continue
    m = rel_re.search(line)
    if m and cur is not None:
        t = m.group(1)
        t = re.sub(r"^\.text\.", "", t)          # section symbol -> function
        t = re.sub(r"\+0x[0-9a-f]+$", "", t)
        graph[cur].add(t)
def demangle(names):
    try:
        out = subprocess.run(["c++filt"], input="\n".join(names), capture_output=True, text=True).stdout.split("\n")
        return dict(zip(names, out))
    except Exception:
        return {n: n for n in names}
# Roots: the monomorphic entry points of both float types (clutch_control::instances).
roots = [s for s in graph if re.search(r"9instances\d+(step|new|with_eps_table)_f(32|64)", s)]
for want in ("step_f32", "step_f64", "new_f32", "new_f64"):
    if not any(want in r for r in roots):
        print(f"FAIL: clutch_control::instances::{want} not found in the rlib"); sys.exit(1)
seen, stack = set(), list(roots)
while stack:
    s = stack.pop()
    if s in seen: continue
    seen.add(s); stack.extend(graph.get(s, ()))
dm = demangle(sorted(seen))
bad = [s for s in seen if BAD.search(s) or BAD.search(dm.get(s, s).replace("::", ".."))]
print(f"roots: {', '.join(dm.get(r, r) for r in roots)}")
print(f"reachable symbols: {len(seen)}")
for s in sorted(seen):
    if s not in graph or not graph[s]:
        pass
ext = sorted(s for s in seen if s not in graph and "anon." not in s)
print("reachable symbols without code in these rlibs (compiler-builtins / intrinsics):", ", ".join(dm.get(s, s) for s in ext) or "none")
fail = False
if bad:
    fail = True
    for s in sorted(bad): print("REACHABLE PANIC PATH:", dm.get(s, s))
und = [l.strip() for l in open(undef) if l.strip()]
dmu = demangle(und)
und_bad = [u for u in und if (BAD.search(u) or BAD.search(dmu.get(u, u).replace("::", "..")))
           and "Formatter9write_str" not in u]
for u in und_bad:
    fail = True; print("CRATE REFERENCES PANIC MACHINERY:", dmu.get(u, u))
if fail:
    print("FAIL"); sys.exit(1)
print("OK: Controller::step/new reach no panic machinery; the crate references none (except Formatter::write_str in Display)")
PY

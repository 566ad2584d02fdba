#!/usr/bin/env bash
# The project's test command (README "bash tests/run.sh"; .ci/run runs exactly this).
#
#   1. rustfmt and clippy (fail fast; installs the rustup components when missing),
#   2. the Python peer venv at tests/.venv (created or rebuilt when tests/requirements.txt
#      or the Python version changed; a hash stamp is kept inside the venv),
#   3. cargo test, dev profile (dependencies are built at opt-level 2, see Cargo.toml),
#      with HSFM_PEER_PYTHON pointing the peer tests at the venv's interpreter.
#
# Idempotent; works from any directory; needs Rust (rustup) and python3 with the venv module.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

section() { printf '\n== %s ==\n' "$*"; }

section "toolchain"
for comp in clippy rustfmt; do
    case "$comp" in
        clippy) probe=(cargo clippy --version) ;;
        rustfmt) probe=(cargo fmt --version) ;;
    esac
    if ! "${probe[@]}" >/dev/null 2>&1; then
        echo "installing rustup component $comp"
        rustup component add "$comp"
    fi
done
cargo --version
cargo clippy --version
cargo fmt --version

section "cargo fmt --check"
cargo fmt --all --check

section "cargo clippy"
cargo clippy --all-targets --locked -- -D warnings

section "the library alone (--no-default-features: no DDS, iceoryx2 or clap)"
cargo clippy --no-default-features --all-targets --locked -- -D warnings

section "system tools for the DDS tests"
# DDS tests run in a private loopback-only network namespace (DESIGN §6): unshare (util-linux)
# and ip (iproute2). Installed from Debian's packages when missing (CI runs as root).
if ! command -v ip >/dev/null 2>&1; then
    if [[ "$(id -u)" -eq 0 ]] && command -v apt-get >/dev/null 2>&1; then
        echo "installing iproute2"
        apt-get update -qq && apt-get install -y -qq iproute2 >/dev/null
    else
        echo "warning: 'ip' (iproute2) missing and not root: the DDS tests will be skipped or fail" >&2
    fi
fi
command -v unshare ip

section "python peer venv (tests/.venv)"
VENV="$ROOT/tests/.venv"
REQ="$ROOT/tests/requirements.txt"
STAMP="$VENV/.requirements.sha256"
PY="${PYTHON:-python3}"
want="$( { sha256sum "$REQ" | cut -d' ' -f1; "$PY" -c 'import sys; print(sys.version)'; } | sha256sum | cut -d' ' -f1)"
have="$(cat "$STAMP" 2>/dev/null || true)"
if [[ ! -x "$VENV/bin/python" || "$want" != "$have" ]]; then
    echo "creating $VENV from $REQ"
    rm -rf "$VENV"
    if ! "$PY" -m venv "$VENV"; then
        echo "error: '$PY -m venv' failed; on Debian install python3-venv (apt-get install python3-venv)" >&2
        exit 1
    fi
    "$VENV/bin/python" -m pip install --quiet --no-input -r "$REQ"
    echo "$want" >"$STAMP"
else
    echo "up to date ($REQ unchanged)"
fi
"$VENV/bin/python" -c 'import evo.core.geometry; from importlib.metadata import version as v; import rclpy, cyclonedds; print(" ".join(f"{p} {v(p)}" for p in ("evo", "numpy", "scipy", "ros-rclpy", "cyclonedds")))'

section "cargo test"
export HSFM_PEER_PYTHON="$VENV/bin/python"
# Doc tests, then the library, binary and integration tests (examples are built by clippy
# above; they hold no tests). The run closes on one line with the totals.
LOG="$(mktemp)"
trap 'rm -f "$LOG"' EXIT
set +e
{ cargo test --locked --doc && cargo test --locked --lib --bins --tests; } 2>&1 | tee "$LOG"
status=${PIPESTATUS[0]}
set -e
passed=$(awk '/^test result:/ { for (i = 1; i <= NF; i++) if ($(i + 1) ~ /^passed/) s += $i } END { print s + 0 }' "$LOG")
failed=$(awk '/^test result:/ { for (i = 1; i <= NF; i++) if ($(i + 1) ~ /^failed/) s += $i } END { print s + 0 }' "$LOG")
if [[ "$status" -ne 0 ]]; then
    echo "cargo test failed (exit $status)"
    echo "$passed passed, $failed failed"
    exit "$status"
fi

section "all tests passed"
echo "$passed passed, $failed failed"

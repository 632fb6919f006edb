#!/usr/bin/env bash
# Build the peers' own environment for the STL speed benchmark (bench/stl_speed.py).
#
# The peers (rtamt, stlrom, optionally stljax) are never project dependencies: they go into
# bench/.venv, a venv made with --system-site-packages so that it also sees numpy, torch and
# the editable stepstl of the system Python. Every pip install is constrained by
# constraints.txt at the repo root so that torch stays at the pinned CPU wheel.
#
# Usage (from anywhere):   bash bench/setup_peers.sh
# Then:                    bench/.venv/bin/python bench/stl_speed.py [--quick] [--json PATH]
# Environment:             PYTHON=python3.11 to choose the base interpreter (default: python3)
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
venv="$here/.venv"
constraints="$root/constraints.txt"
base_python="${PYTHON:-python3}"

log() { printf '[setup_peers] %s\n' "$*"; }

# stlrom 0.3.0 builds its parser from source and needs flex and bison.
if ! command -v flex >/dev/null 2>&1 || ! command -v bison >/dev/null 2>&1; then
    if command -v apt-get >/dev/null 2>&1; then
        sudo=""
        [ "$(id -u)" -ne 0 ] && sudo="sudo"
        log "installing flex and bison with apt-get (needed to build stlrom)"
        $sudo apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq flex bison
    else
        log "flex/bison missing and no apt-get: install them by hand, stlrom will fail to build"
    fi
fi

if [ ! -x "$venv/bin/python" ]; then
    log "creating $venv (with --system-site-packages)"
    "$base_python" -m venv --system-site-packages "$venv"
fi
py="$venv/bin/python"
pip() { "$py" -m pip install --disable-pip-version-check -c "$constraints" "$@"; }

# Fail loudly if the base interpreter does not see the project and its pinned torch.
"$py" - <<'EOF'
import numpy, stepstl  # noqa: F401
try:
    import torch
    print(f"[setup_peers] base ok: numpy {numpy.__version__}, torch {torch.__version__}")
except ImportError:
    print(f"[setup_peers] base ok: numpy {numpy.__version__}, no torch (smooth rows skipped)")
EOF

log "installing rtamt 0.4.10 and stlrom 0.3.0"
pip "rtamt==0.4.10" "stlrom==0.3.0"

# Optional: stljax for the smooth-robustness row. Failure is tolerated.
log "trying stljax 1.1.3 + jax (optional)"
if pip "stljax==1.1.3" jax; then
    log "stljax installed"
else
    log "stljax/jax did not install; the benchmark will skip that column"
fi

"$py" - <<'EOF'
import importlib
from importlib.metadata import version
for name in ("rtamt", "stlrom", "stljax", "jax", "torch"):
    try:
        importlib.import_module(name)
        print(f"[setup_peers] {name:7s} {version(name)}")
    except Exception as exc:  # report, never fail: the benchmark skips missing peers
        print(f"[setup_peers] {name:7s} missing ({type(exc).__name__}: {exc})")
EOF
log "done: run  $venv/bin/python $here/stl_speed.py"

#!/usr/bin/env bash
# Set up this checkout on a fresh Debian machine: system libraries, a virtualenv in .venv,
# and the project with its test tools. Safe to run again; it only adds what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

need_apt=()
command -v python3 >/dev/null 2>&1 || need_apt+=(python3)
python3 -c "import venv, ensurepip" 2>/dev/null || need_apt+=(python3-venv)
# libOSMesa renders the rollout frames offscreen (without it we fall back to PyBullet's tiny renderer).
ldconfig -p 2>/dev/null | grep -q libOSMesa.so || need_apt+=(libosmesa6)
# Debian's chromium and its driver run the viewer's browser tests (no browser is downloaded).
command -v chromium >/dev/null 2>&1 || need_apt+=(chromium)
command -v chromedriver >/dev/null 2>&1 || need_apt+=(chromium-driver)
if [ ${#need_apt[@]} -gt 0 ]; then
    if [ "$(id -u)" = 0 ]; then
        # shellcheck source=scripts/setup_apt.sh
        . scripts/setup_apt.sh
        echo "setup: installing ${need_apt[*]} with apt-get (a minute or two) ..." >&2
        export DEBIAN_FRONTEND=noninteractive
        apt_run update -qq
        apt_run install -y -qq "${need_apt[@]}"
    else
        echo "setup: missing ${need_apt[*]}; run: sudo apt-get install -y ${need_apt[*]}" >&2
        echo "setup: (chromium and chromium-driver are only needed for the viewer's browser tests, which skip without them)" >&2
        python3 -c "import venv, ensurepip" 2>/dev/null || exit 1  # cannot continue without them
    fi
fi

if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
extras="${BOXPLAN_EXTRAS:-dev,peers,cluster}"
stamp=".venv/.installed-$(sha1sum pyproject.toml | cut -c1-12)-${extras//,/_}"
if [ ! -f "$stamp" ]; then
    echo "setup: installing the project and its dependencies into .venv (extras: ${extras}; a few minutes) ..." >&2
    log=.venv/install.log
    # every package pip collects is named as it goes (the whole output is in the log)
    if ! { .venv/bin/python -m pip install --disable-pip-version-check --upgrade pip \
           && .venv/bin/python -m pip install --disable-pip-version-check -e ".[${extras}]"; } 2>&1 \
           | tee "$log" | { grep --line-buffered -E "^(Collecting|Successfully installed)" || true; } \
           | sed -u -e 's/^Collecting /setup:   collecting /' -e 's/^Successfully installed.*/setup:   installed/' >&2; then
        tail -n 30 "$log" >&2
        echo "setup: pip install failed; the full log is in $log" >&2
        exit 1
    fi
    touch "$stamp"
fi

# The project's bytecode, written now even where PYTHONDONTWRITEBYTECODE is set: otherwise every
# script (and the test suite's hundreds of them) compiles the sources again at start-up (0.1 s each).
.venv/bin/python -m compileall -q -j 0 maps planners sim scripts >/dev/null

# Compile the numba kernels into their on-disk cache now, by running the real pipeline once per
# planner on a small map, so that the first run_sim.py is as quick as the second. Redone when
# the compiled sources change.
kernels=".venv/.kernels-$(cat planners/*.py planners/*/*.py maps/*.py sim/motion/*.py | sha1sum | cut -c1-12)"
if [ ! -f "$kernels" ]; then
    echo "setup: compiling the planning kernels with numba, one trial run per planner (once, about a minute) ..." >&2
    tmp=$(mktemp -d)
    trial() {   # trial WHAT COMMAND...: run it quietly; on failure show the end of its log and stop
        local what=$1
        shift
        if ! "$@" >"$tmp/log" 2>&1; then
            tail -n 20 "$tmp/log" >&2
            echo "setup: the trial $what failed (above)" >&2
            rm -rf "$tmp"
            exit 1
        fi
    }
    n=0
    for planner in astar birrt; do
        n=$((n + 1))
        start=$(date +%s)
        echo "setup:   $planner ($n of 2) ..." >&2
        trial "run with $planner" .venv/bin/python scripts/run_sim.py --map room --planner "$planner" --no-render \
            --out "$tmp/$planner"
        echo "setup:   $planner done in $(( $(date +%s) - start )) s" >&2
    done
    # the exact checker's distances, the swept-triangle test (--shorten) and the mesh voxeliser
    start=$(date +%s)
    echo "setup:   validate --shorten and import_mesh ..." >&2
    trial validation .venv/bin/python scripts/validate.py --map room --path "$tmp/astar/report.json" \
        --clearance 0.01 --shorten "$tmp/short.csv" --no-render --out "$tmp/validate"
    trial "mesh import" .venv/bin/python scripts/make_example_mesh.py "$tmp/building.stl"
    trial "mesh import" .venv/bin/python scripts/import_mesh.py "$tmp/building.stl" --pitch 0.25 --out "$tmp/building.txt"
    echo "setup:   done in $(( $(date +%s) - start )) s" >&2
    rm -rf "$tmp"
    rm -f .venv/.kernels-*
    touch "$kernels"
fi

#!/usr/bin/env bash
# Idempotent set-up: creates .venv at the repo root and installs the pinned ROS 2 Jazzy wheels,
# the scientific stack and the jlo packages (editable). Safe to run again: pip skips what is
# already satisfied, so a second run takes a few seconds.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${JLO_VENV:-$repo/.venv}"
python="${PYTHON:-python3}"
if [ ! -x "$venv/bin/python" ]; then
  echo "[setup] creating $venv"
  "$python" -m venv "$venv"
fi
stamp="$venv/.jlo-setup-stamp"
# The stamp is a hash of everything that decides what gets installed; any change re-runs pip.
want="$(cat "$repo/scripts/requirements.txt" "$repo/scripts/setup.sh" "$repo/scripts/register_ament.py" \
  "$repo/jlo_msgs_py/jlo_msgs_py/signal_launcher.c" "$repo/jlo_msgs_py/jlo_msgs_py/early_signals.py" \
  "$repo"/jlo_*/setup.py "$repo"/jlo_*/setup.cfg "$repo"/jlo_*/package.xml | sha256sum | cut -d' ' -f1)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  echo "[setup] $venv is up to date"
  exit 0
fi
# One line per step here; each step's own output (pip's, the compiler's) goes to $log. A step
# that fails shows its last lines; an ERROR line of a step that went on (pip's resolver) is shown too.
log="$venv/setup.log"
: > "$log"
step() {  # step "what it does" command...
  local what="$1" out rc=0
  shift
  echo "[setup] $what"
  out="$("$@" 2>&1)" || rc=$?
  printf '%s\n' "$out" >> "$log"
  grep -E '^(ERROR|error):' <<< "$out" >&2 || true
  if [ "$rc" -ne 0 ]; then
    echo "[setup] failed ($what, exit $rc); its last lines (all of them in $log):" >&2
    tail -n 25 <<< "$out" >&2
    exit "$rc"
  fi
}
echo "[setup] installing into $venv (details in $log)"
# pip, setuptools and wheel at the pins of requirements.txt first: an unpinned upgrade brought a
# setuptools that colcon-core (of colcon-common-extensions) refuses.
step "pip, setuptools, wheel" "$venv/bin/python" -m pip install -q \
  $(grep -E '^(pip|setuptools|wheel)==' "$repo/scripts/requirements.txt")
step "the pinned dependencies (scripts/requirements.txt)" \
  "$venv/bin/python" -m pip install -q -r "$repo/scripts/requirements.txt"
# compat mode puts each package's source folder on sys.path, so the repo-root folder of the same
# name (a namespace package) can never shadow it when running from the repo root (setuptools calls
# that mode transitional in its log lines; the pinned setuptools has it).
pkgs=()
for pkg in jlo_msgs_py jlo_model jlo_device jlo_sim jlo_controller jlo_ident jlo_hw; do pkgs+=(-e "$repo/$pkg"); done
step "the jlo packages (editable)" "$venv/bin/python" -m pip install -q --no-deps --no-build-isolation \
  "${pkgs[@]}" --config-settings editable_mode=compat
# Register the packages in the venv's ament index, as colcon does in an install tree, so that
# `ros2 run <pkg> <exe>` resolves <prefix>/lib/<pkg>/<exe> with the venv as a prefix.
step "the ament index" "$venv/bin/python" "$repo/scripts/register_ament.py" "$venv" "$repo"
# A jlo executable holds SIGINT/SIGTERM back from its interpreter's start-up until its signal
# layer is installed (jlo_msgs_py/early_signals.py, docs/signals.md); the name sorts first.
site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
rm -f "$site/_jlo_early_signals.pth"
step "the signal layer's .pth" "$venv/bin/python" "$repo/jlo_msgs_py/jlo_msgs_py/early_signals.py" \
  "$site/00-jlo-early-signals.pth"
# ... and, where a C compiler is at hand, from the interpreter's very first instruction: the jlo
# console scripts start through a launcher that blocks the two signals and execs the venv's python
# (jlo_msgs_py/signal_launcher.c); without one they start as pip wrote them (the .pth above only).
launcher="$venv/bin/jlo-python"
if command -v cc > /dev/null && cc -O2 -o "$launcher.tmp" "$repo/jlo_msgs_py/jlo_msgs_py/signal_launcher.c" >> "$log" 2>&1; then
  mv -f "$launcher.tmp" "$launcher"
  step "the signal launcher (compiled) for the jlo console scripts" \
    "$venv/bin/python" "$repo/jlo_msgs_py/jlo_msgs_py/early_signals.py" --scripts "$venv/bin" "$launcher"
else
  rm -f "$launcher" "$launcher.tmp"
  step "the jlo console scripts (no C compiler: without the signal launcher)" \
    "$venv/bin/python" "$repo/jlo_msgs_py/jlo_msgs_py/early_signals.py" --scripts "$venv/bin" "$venv/bin/python"
fi
echo "$want" > "$stamp"
echo "[setup] done"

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
echo "[setup] installing dependencies into $venv"
"$venv/bin/python" -m pip install -q --upgrade pip setuptools wheel
"$venv/bin/python" -m pip install -q -r "$repo/scripts/requirements.txt"
for pkg in jlo_msgs_py jlo_model jlo_device jlo_sim jlo_controller jlo_ident jlo_hw; do
  # compat mode puts the package's source folder on sys.path, so the repo-root folder of the
  # same name (a namespace package) can never shadow it when running from the repo root.
  "$venv/bin/python" -m pip install -q --no-deps --no-build-isolation -e "$repo/$pkg" \
    --config-settings editable_mode=compat
done
# Register the packages in the venv's ament index, as colcon does in an install tree, so that
# `ros2 run <pkg> <exe>` resolves <prefix>/lib/<pkg>/<exe> with the venv as a prefix.
"$venv/bin/python" "$repo/scripts/register_ament.py" "$venv" "$repo"
# A jlo executable holds SIGINT/SIGTERM back from its interpreter's start-up until its signal
# layer is installed (jlo_msgs_py/early_signals.py, docs/signals.md); the name sorts first.
site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
rm -f "$site/_jlo_early_signals.pth"
"$venv/bin/python" "$repo/jlo_msgs_py/jlo_msgs_py/early_signals.py" "$site/00-jlo-early-signals.pth"
# ... and, where a C compiler is at hand, from the interpreter's very first instruction: the jlo
# console scripts start through a launcher that blocks the two signals and execs the venv's python
# (jlo_msgs_py/signal_launcher.c); without one they start as pip wrote them (the .pth above only).
launcher="$venv/bin/jlo-python"
if command -v cc > /dev/null && cc -O2 -o "$launcher.tmp" "$repo/jlo_msgs_py/jlo_msgs_py/signal_launcher.c"; then
  mv -f "$launcher.tmp" "$launcher"
  "$venv/bin/python" "$repo/jlo_msgs_py/jlo_msgs_py/early_signals.py" --scripts "$venv/bin" "$launcher"
else
  rm -f "$launcher" "$launcher.tmp"
  "$venv/bin/python" "$repo/jlo_msgs_py/jlo_msgs_py/early_signals.py" --scripts "$venv/bin" "$venv/bin/python"
fi
echo "$want" > "$stamp"
echo "[setup] done"

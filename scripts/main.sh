#!/usr/bin/env bash
# The main job (the README's first command): set up, then run the pulse experiment of Sec. 5.2 /
# Fig. 5.7 -- 10 Nm torque pulses during 92 s of walking -- with the thesis's three controllers
# (PD*, FL without and FL with feedforward) and the preview controller, through the real node graph
# (plant and each controller as separate processes in lock-step, the reference in the controller's
# process), one bag per controller, the metrics computed from the bags and cross-checked against the
# offline core, next to both floors (the lowest RMSE any motor trajectory within the limits reaches,
# causal and with preview), each RMSE also as a ratio to the preview floor (scenario `headline`);
# preview also on the realistic plant (offline; `--set realistic_ros=true` puts it through the graph
# too). Two worker processes do the offline half on both cores before the first ROS run and read the
# bags back after the last one (`--serial`: all in one process). Prints one summary table; writes
# results.md (that table first, every other below),
# results.json, the plots and the bags into one folder (default: output/).
#
#   scripts/main.sh                 # the headline experiment, into output/
#   scripts/main.sh --foxglove      # ... and watch the runs live (docs/foxglove.md)
#   scripts/main.sh -o /tmp/run     # elsewhere
#   scripts/main.sh --short         # 3 s instead of 92 s (a smoke test)
#   scripts/main.sh pulses          # the thesis's three controllers only (pulses scenario)
#   scripts/main.sh all             # every checked-in scenario (Figs. 5.4-5.8, switching, sweep)
#
# Any argument goes to `ros2 run jlo_controller experiment` (see docs/experiments.md).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$repo/scripts/setup.sh"
cd "$repo"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
scenarios=()
while [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; do scenarios+=("$1"); shift; done
[ ${#scenarios[@]} -gt 0 ] || scenarios=(headline)
exec "$repo/.venv/bin/ros2" run jlo_controller experiment "${scenarios[@]}" -o "$repo/output" "$@"

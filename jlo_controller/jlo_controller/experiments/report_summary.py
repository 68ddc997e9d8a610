"""The one table an experiment prints first: per controller its RMSE over the run with ideal and
with realistic sensing, its ratio to the preview floor, the thesis's figure, and whether its ROS
run gave the offline core's numbers bit for bit. Every other number (per metric, between the
pulses, both floors, limits, sweeps) is in results.md below it (:func:`.report.markdown`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from .report import ScenarioResult


def _nm(v: Any) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.4f}"


def _ratio(v: Any) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.2f}x"


def _checked(r: ScenarioResult | None, label: str) -> str:
    """What the row's numbers are: ROS runs checked against the offline core, or offline only."""
    if r is None:
        return ""
    ag = r.agreement.get(label)
    if ag is not None:
        return "yes, 0 diff" if ag.agree else f"NO (max diff {ag.worst:.3g})"
    return {"external": "external plant", "ros": "ROS only"}.get(r.path, "offline only")


def summary_markdown(results: Sequence[ScenarioResult]) -> str:
    """One row per controller of every scenario (a ``<name>_realistic`` result joins its ideal
    scenario's rows), then both floors of a scenario that has them."""
    from .scenario import REALISTIC_SUFFIX

    by_name = {r.scenario.name: r for r in results}
    out = ["| scenario | controller | RMSE ideal [Nm] | RMSE realistic [Nm] | / preview floor (ideal, realistic) "
           "| thesis [Nm] | ROS == offline (ideal, realistic) |",
           "|---|---|---|---|---|---|---|"]
    for r in results:
        name = r.scenario.name
        if name.endswith("_realistic") and name.removesuffix("_realistic") in by_name:
            continue  # shown in its ideal scenario's rows
        real = by_name.get(name + "_realistic")
        real_scores = {s.label.removesuffix(REALISTIC_SUFFIX): s for s in real.scores} if real else {}
        for s in r.scores:
            q = real_scores.get(s.label)
            ratios = _ratio(s.scalars.get("ratio_to_floor"))
            if q is not None:
                ratios += ", " + _ratio(q.scalars.get("ratio_to_floor"))
            checked = _checked(r, s.label) + (f"; {_checked(real, q.label)}" if q is not None else "")
            thesis = r.scenario.thesis.get(s.label, {}).get("rmse_nm")
            out.append(f"| {name} | {s.label} | {_nm(s.scalars.get('rmse_nm'))} | "
                       f"{_nm(q.scalars.get('rmse_nm')) if q is not None else '-'} | {ratios} | {_nm(thesis)} | "
                       f"{checked} |")
        if r.floors is not None:
            rf = real.floors if real is not None else None
            for mode in ("preview", "causal"):
                ideal = getattr(r.floors, mode).rmse_nm
                realistic = getattr(rf, mode).rmse_nm if rf is not None else None
                ratio = f"{ideal / r.floors.preview.rmse_nm:.2f}x" if r.floors.preview.rmse_nm > 0 else "-"
                if rf is not None and rf.preview.rmse_nm > 0:
                    ratio += f", {realistic / rf.preview.rmse_nm:.2f}x"
                out.append(f"| {name} | floor ({mode}) | {_nm(ideal)} | {_nm(realistic)} | {ratio} | - | "
                           "(offline, on the model) |")
    return "\n".join(out)

"""bench_foxglove's printing: a window's line and the summary per watcher (rates, ratios to the
neighbouring windows without a watcher, CPU per cycle, threads, the bridge's counters)."""

from __future__ import annotations

import statistics

from foxglove_watchers import Watcher


def per_cycle(r: dict, what: str, k: str, scale: float) -> float:
    return r[what].get(k, 0.0) / r["rate"] * scale if r["rate"] > 0 else float("nan")


def show(label: str, r: dict, loop_names: list[str]) -> str:
    s = (f"{label:28s} loop {r['rate']:6.0f} cycles/s  "
         + "  ".join(f"{k} {per_cycle(r, 'cpu', k, 1e6):4.0f} us {per_cycle(r, 'runs', k, 1):4.1f} runs"
                     for k in loop_names)
         + "  /cycle" + f"  load {r['load']}")
    extra = [k for k in r["cpu"] if k not in loop_names]
    if extra:
        s += "  | " + ", ".join(f"{k} {r['cpu'][k]:.2f} cores" for k in extra)
    return s


def show_waits(r: dict) -> str:
    if "waits" not in r:
        return ""
    return "\n    the loop's threads waited, per cycle, behind: " + ", ".join(
        f"{g} {us:.0f} us" for g, us in sorted(r["waits"].items(), key=lambda x: -x[1]))


def show_threads(r: dict, loop_names: list[str]) -> str:
    """``--threads``: per process of the window, its thread groups with cores and switches per second."""
    if "threads" not in r:
        return ""
    out = []
    for k, groups in r["threads"].items():
        busy = sorted(((g, v) for g, v in groups.items() if v[1] >= 0.002 or v[2] + v[3] >= 20),
                      key=lambda x: -x[1][1])
        total = [sum(v[i] for v in groups.values()) for i in range(4)]
        out.append(f"\n    {k} threads ({total[0]:.0f}: {total[1]:.3f} cores, {total[2]:.0f} vol + {total[3]:.0f} "
                   "invol switches/s): " + ", ".join(f"{g} x{n} {c:.3f} cores {v:.0f}+{i:.0f}/s"
                                                     for g, (n, c, v, i) in busy))
    return "".join(out)


def report_window(rows: list[tuple[str, dict]], w: Watcher, i: int, r: dict, loop_names: list[str]) -> None:
    """A W window: to ``rows``, and its line (with the client's rate and the bridge's counters)."""
    rows.append((w.spec, r))
    line = show(f"{i + 1}: {w.spec}", r, loop_names)
    if "client" in r:
        n = sum(r["client"]["messages"].values()) / r["client"]["seconds"]
        r["client_per_s"] = n
        counters = ", ".join(f"{k} {v}" for k, v in r["bridge"].items())
        line += (f"; client {n:.0f} msgs/s; bridge {counters}; "
                 f"bridge {r['cpu']['bridge'] / max(n, 1.0) * 1e6:.0f} us/msg, with the client "
                 f"{(r['cpu']['bridge'] + r['cpu']['client']) / max(n, 1.0) * 1e6:.1f} us/msg")
    print(line + show_waits(r) + show_threads(r, loop_names), flush=True)


def lost_share(mine: list[dict]) -> str:
    """The bridge's subscriptions' losses before its pump took them, as a share of what came (its
    ``lost_before_take`` against ``received`` + it, per round), when its counters have them."""
    shares = [r["bridge"]["lost_before_take"] / max(1, r["bridge"]["lost_before_take"] + r["bridge"]["received"])
              for r in mine if "lost_before_take" in r.get("bridge", {})]
    if not shares:
        return ""
    return (f"; lost before the bridge took them median {statistics.median(shares) * 100:.0f} % "
            f"({', '.join(f'{x * 100:.0f}' for x in shares)})")


def print_summary(rows: list[tuple[str, dict]], watchers: list[Watcher], loop_names: list[str]) -> None:
    without = [r for k, r in rows if k == "without"]
    print(f"without: loop median {statistics.median(r['rate'] for r in without):.0f} cycles/s, "
          f"min {min(r['rate'] for r in without):.0f}, max {max(r['rate'] for r in without):.0f} "
          f"({len(without)} windows); load {min(r['load'] for r in without)}-{max(r['load'] for r in without)}")
    for w in watchers:
        ratios, mine = [], []
        for i, (k, r) in enumerate(rows):
            if k == w.spec:
                ratios.append(r["rate"] / ((rows[i - 1][1]["rate"] + rows[i + 1][1]["rate"]) / 2))
                mine.append(r)
        cpu = "; ".join(f"{k} {statistics.median(per_cycle(r, 'cpu', k, 1e6) for r in without):.0f} -> "
                        f"{statistics.median(per_cycle(r, 'cpu', k, 1e6) for r in mine):.0f} us/cycle"
                        for k in loop_names)
        if mine and "waits" in mine[0]:
            behind = [sum(v for g, v in r["waits"].items() if g not in ("loop", "other", "idle")) for r in mine]
            cpu += f"; the loop waited behind it median {statistics.median(behind):.0f} us/cycle"
        print(f"{w.spec}: loop with / without (its neighbours) median {statistics.median(ratios) * 100:.1f} %, "
              f"min {min(ratios) * 100:.1f} %, max {max(ratios) * 100:.1f} % over {len(ratios)} rounds "
              f"({', '.join(f'{x * 100:.0f}' for x in ratios)}); {cpu}"
              + (f"; client median {statistics.median(r['client_per_s'] for r in mine):.0f} msgs/s"
                 if mine and "client_per_s" in mine[0] else "")
              + lost_share(mine)
              + ("; target >= 90 %" if w.kind == "bridge" else ""), flush=True)
        if mine and "threads" in mine[0]:
            for k in [k for k in mine[0]["threads"] if k not in loop_names]:
                groups = sorted({g for r in mine for g in r["threads"].get(k, {})})
                med = {g: [statistics.median(r["threads"].get(k, {}).get(g, (0, 0.0, 0.0, 0.0))[i] for r in mine)
                           for i in range(4)] for g in groups}
                total = [statistics.median(sum(v[i] for v in r["threads"].get(k, {}).values()) for r in mine)
                         for i in range(1, 4)]
                print(f"    {k} threads, medians: {total[0]:.3f} cores, {total[1]:.0f} vol + {total[2]:.0f} invol "
                      "switches/s; " + ", ".join(f"{g} x{n:.0f} {c:.3f} cores {v:.0f}+{i:.0f}/s" for g, (n, c, v, i)
                                                  in sorted(med.items(), key=lambda x: -x[1][1])
                                                  if c >= 0.002 or v + i >= 20), flush=True)

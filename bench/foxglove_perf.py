"""bench_foxglove's ``--perf``: where a loop process's CPU per cycle goes with a watcher beside it, from
the perf recordings of each window (:mod:`perf_split` reads them), and how it is printed.
"""

from __future__ import annotations

import statistics
from pathlib import Path
from typing import Any

import perf_split


def perf_profile(stem: Path, r: dict, groups: dict[str, set[int]]) -> dict:
    """One window's recordings of one loop process, per cycle: CPU (us) by shared object and by
    symbol, and the threads it woke by the woken's process and by its thread name."""
    by_dso, by_sym = perf_split.split(Path(f"{stem}.cpu"))
    wake = Path(f"{stem}.wake")
    by_group, by_name = perf_split.wakeups(wake, groups) if wake.exists() else ({}, {})
    cycles = r["rate"] * r["seconds"]
    return {"dso": {k: v / cycles * 1e6 for k, v in by_dso.items()},
            "sym": {f"{d} {s}": v / cycles * 1e6 for (d, s), v in by_sym.items()},
            "woke": {k: v / cycles for k, v in by_group.items()},
            "woke_thread": {k: v / cycles for k, v in by_name.items()}}


def print_perf(rows: list[tuple[str, dict]], watchers: list[Any], loop_names: list[str], top: int = 12) -> None:
    """Per watcher (``.spec``: its rows' key) and loop process: the median us per cycle of each shared
    object without and with it, and the functions whose median grew most."""
    def med(rs: list[dict], k: str, part: str, key: str) -> float:
        return statistics.median(r["perf"][k][part].get(key, 0.0) for r in rs) if rs else 0.0

    without = [r for k, r in rows if k == "without" and "perf" in r]
    for w in watchers:
        mine = [r for k, r in rows if k == w.spec and "perf" in r]
        for k in loop_names:
            rs = [r for r in without + mine if k in r["perf"]]
            woke = sorted({x for r in rs for x in r["perf"][k]["woke_thread"]},
                          key=lambda x: -med(mine, k, "woke_thread", x))
            print(f"perf {w.spec} {k}: threads it woke per cycle, without -> with (median): "
                  + ", ".join(f"{x} {med(without, k, 'woke_thread', x):.2f} -> {med(mine, k, 'woke_thread', x):.2f}"
                              for x in woke[:8]), flush=True)
            for part, n in (("dso", 8), ("sym", top)):
                keys = {x for r in rs for x in r["perf"][k][part]}
                grew = sorted(((med(mine, k, part, x) - med(without, k, part, x), x) for x in keys), reverse=True)
                total = sum(med(mine, k, part, x) - med(without, k, part, x) for x in keys)
                what = "shared objects" if part == "dso" else "functions"
                print(f"perf {w.spec} {k}: {what} that grew most (us/cycle without -> with, median; "
                      f"all together {total:+.1f}):", flush=True)
                for d, x in grew[:n]:
                    print(f"    {med(without, k, part, x):7.2f} -> {med(mine, k, part, x):7.2f} ({d:+.2f})  {x}")
        for k in sorted({x for r in mine for x in r["perf"]} - set(loop_names)):  # the watcher's own CPU
            ws = [r for r in mine if k in r["perf"]]
            for part, n in (("dso", 8), ("sym", top)):
                keys = sorted({x for r in ws for x in r["perf"][k][part]}, key=lambda x: -med(ws, k, part, x))
                what = "shared objects" if part == "dso" else "functions"
                print(f"perf {w.spec}: {k}'s own CPU, top {what} (us per loop cycle, median):", flush=True)
                for x in keys[:n]:
                    print(f"    {med(ws, k, part, x):7.2f}  {x}")

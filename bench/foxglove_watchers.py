"""``bench_foxglove.py --watch`` specs: what a W window runs beside the loop, parsed from
``kind+modifier+modifier=value`` (the modifiers are listed in bench_foxglove's docstring)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Watcher:
    """What a W window runs beside the loop (see the module docstring)."""

    spec: str
    kind: str = ""
    reliable: bool = False
    depth: int | None = None
    notake: bool = False
    transport: str | None = None
    nice: int | None = None
    params: list[str] = field(default_factory=list)
    cores: float = 0.25
    idle: bool = False
    profile: str | None = None
    shm_normal: bool = False
    cpus: set[int] | None = None
    src: str | None = None
    quota: tuple[int, int] | None = None
    client_idle: bool = False
    client_nice: int | None = None
    topics: list[str] | None = None

    @classmethod
    def parse(cls, spec: str) -> Watcher:
        kind, *mods = spec.split("+")
        if kind not in ("bridge", "bridge-idle", "reader", "hog"):
            raise SystemExit(f"bench_foxglove: --watch {spec}: unknown watcher {kind!r} "
                             "(bridge, bridge-idle, reader, hog)")
        w = cls(spec, kind)
        for m in mods:
            key, _, val = m.partition("=")
            if key in _FLAGS:
                setattr(w, _FLAGS[key], True)
            elif key in _VALUES:
                attr, conv = _VALUES[key]
                setattr(w, attr, conv(val))
            elif key in ("udp", "shm"):
                w.transport = {"udp": "UDPv4", "shm": "SHM"}[key]
            elif key == "param":
                w.params.append(val)
            else:
                raise SystemExit(f"bench_foxglove: --watch {spec}: unknown modifier {m!r}")
        return w


def _quota(v: str) -> tuple[int, int]:
    """``RUNTIME_US/PERIOD_US`` -> (runtime, period) in microseconds."""
    run, _, period = v.partition("/")
    q = (int(run), int(period or 100_000))
    if not (1000 <= q[0] and 1000 <= q[1] <= 1_000_000):
        raise SystemExit(f"bench_foxglove: +quota={v}: runtime and period in us, each >= 1000, period <= 1 s")
    return q


# The modifiers without a value (each sets that field) and with one (field, parser).
_FLAGS = {"reliable": "reliable", "idle": "idle", "notake": "notake", "shm-normal": "shm_normal",
          "client-idle": "client_idle"}
_VALUES = {"profile": ("profile", str), "src": ("src", str), "depth": ("depth", int), "nice": ("nice", int),
           "client-nice": ("client_nice", int),
           "topics": ("topics", lambda v: [t if t.startswith("/") else "/" + t for t in v.split(",")]),
           "cores": ("cores", float), "quota": ("quota", _quota),
           "cpu": ("cpus", lambda v: {int(c) for c in v.split(",")})}

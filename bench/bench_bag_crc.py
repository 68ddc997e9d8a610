"""What checking the MCAP chunk CRC32s costs a reader: one offline bag read twice side by
side, once as written (every chunk has its CRC) and once with the CRCs zeroed (not checked).

    .venv/bin/python bench/bench_bag_crc.py [--seconds 60] [--repeats 3]

Prints the best-of-N wall time of ``BagReader.topic_arrays`` for /jlo/state and /jlo/command, of
``BagReader.verify()`` (what ``ros2 bag info`` adds), and the ratios. Runs < 1 minute.
"""

from __future__ import annotations

import argparse
import os
import shutil
import struct
import tempfile
import time
from pathlib import Path

from jlo_ident.core import excitation as ex
from jlo_ident.offline import write_bag
from jlo_msgs_py.bag import BagReader
from jlo_msgs_py.bag.mcapfile import McapFile

from jlo_msgs_py import topics


def _read(path: Path) -> float:
    t0 = time.perf_counter()
    with BagReader(path) as bag:
        bag.topic_arrays(topics.STATE)
        bag.topic_arrays(topics.COMMAND)
    return time.perf_counter() - t0


def _verify(path: Path) -> float:
    t0 = time.perf_counter()
    with BagReader(path) as bag:
        assert bag.verify() == []
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="bag length in plant seconds (load experiment)")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="bench_crc-"))
    try:
        with_crc = write_bag(root / "crc", ex.load_side(a.seconds))
        without = root / "nocrc"
        shutil.copytree(with_crc, without)
        mcap = next(without.glob("*.mcap"))
        f = McapFile(mcap)
        offsets = [c.offset for c in f.chunks]
        f.close()
        data = bytearray(mcap.read_bytes())
        for off in offsets:
            data[off + 33:off + 37] = struct.pack("<I", 0)
        mcap.write_bytes(bytes(data))
        size = sum(p.stat().st_size for p in with_crc.iterdir())
        print(f"# bench_bag_crc: {a.seconds:g} s bag, {size / 2**20:.1f} MiB, {len(offsets)} chunks, "
              f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}, best of {a.repeats}")
        t_crc = t_no = t_ver = float("inf")
        for _ in range(a.repeats):  # interleaved, so load changes hit both
            t_no = min(t_no, _read(without))
            t_crc = min(t_crc, _read(with_crc))
            t_ver = min(t_ver, _verify(with_crc))
        print(f"read /jlo/state + /jlo/command, CRCs not checked: {t_no:.3f} s")
        print(f"read /jlo/state + /jlo/command, CRCs checked:     {t_crc:.3f} s  (ratio {t_crc / t_no:.3f})")
        print(f"verify() every chunk (ros2 bag info adds this):   {t_ver:.3f} s  (to the read {t_ver / t_no:.3f})")
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

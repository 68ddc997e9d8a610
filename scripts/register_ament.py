"""Register the jlo packages in a venv's ament index (marker, share/<pkg>, lib/<pkg>/<exe>).

colcon does the same in an install tree; pip's editable install does not install data_files or
put console scripts under lib/<pkg>, so we do it here. Idempotent.
"""

from __future__ import annotations

import os
import sys
from importlib import metadata
from pathlib import Path

PACKAGES = ("jlo_msgs_py", "jlo_sim", "jlo_controller", "jlo_ident")


def main(prefix: str, repo: str) -> None:
    root = Path(prefix)
    index = root / "share" / "ament_index" / "resource_index" / "packages"
    index.mkdir(parents=True, exist_ok=True)
    for pkg in PACKAGES:
        (index / pkg).touch()
        share = root / "share" / pkg
        share.mkdir(parents=True, exist_ok=True)
        link = share / "package.xml"
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(Path(repo) / pkg / "package.xml")
        for src, link in ((Path(repo) / pkg / pkg / "config", share / "config"),
                          (Path(repo) / pkg / "launch", share / "launch")):  # launch files (issue 10)
            if src.is_dir():
                if link.is_symlink() or link.exists():
                    link.unlink()
                link.symlink_to(src)
        libdir = root / "lib" / pkg
        libdir.mkdir(parents=True, exist_ok=True)
        for old in libdir.iterdir():
            old.unlink()
        try:
            eps = metadata.distribution(pkg).entry_points
        except metadata.PackageNotFoundError:
            continue
        for ep in eps:
            if ep.group != "console_scripts":
                continue
            script = root / "bin" / ep.name
            target = libdir / ep.name
            if script.exists():
                target.symlink_to(script)
            else:  # scripts installed elsewhere: write a launcher of our own
                target.write_text(f"#!{sys.executable}\nfrom {ep.module} import {ep.attr}\n"
                                  f"raise SystemExit({ep.attr}())\n")
                os.chmod(target, 0o755)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])

"""Wrong places are refused before any work starts, in one line with exit code 2: an output
that cannot be written (identify -o, experiment -o, excite -o/--record), a --scheduler that is
not a Dask scheduler (a real ``python -m http.server``, a closed port, a server that answers
garbage).

Tests run as root, where a chmod'ed directory still takes files: the unwritable places are a
path under a regular file and a directory of /proc (the kernel refuses new files there for
everyone)."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from jlo_controller.experiments import dask_endpoint
from jlo_controller.experiments.cli import main as experiment_main

from jlo_ident import excite_main, identify_main


def _unwritable(tmp_path: Path) -> list[Path]:
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    return [blocker / "out", Path("/proc/1/jlo_out")]


def test_identify_refuses_an_unwritable_output_before_reading_any_bag(tmp_path, capsys) -> None:
    for out in _unwritable(tmp_path):
        # the bag does not exist: an output checked after the bag would report the bag instead
        code = identify_main.main([str(tmp_path / "no_such_bag"), "-o", str(out), "-q"])
        err = capsys.readouterr().err
        assert code == 2, err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and str(out) in lines[0] and "no_such_bag" not in lines[0], err


def test_experiment_refuses_an_unwritable_output_before_any_run(tmp_path, capsys) -> None:
    for out in _unwritable(tmp_path):
        code = experiment_main(["step_1nm", "--offline-only", "--short", "--quiet", "-o", str(out)])
        cap = capsys.readouterr()
        assert code == 2, cap
        lines = cap.err.strip().splitlines()
        assert len(lines) == 1 and str(out) in lines[0] and "-o" in lines[0], cap
        assert "[offline]" not in cap.out and not cap.out.strip(), cap.out


def test_excite_refuses_an_unwritable_bag_before_simulating(tmp_path, capsys) -> None:
    for out in _unwritable(tmp_path):
        code = excite_main.main(["--experiment", "motor", "--offline", "-o", str(out)])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1 and str(out) in err, err


def test_a_writable_output_is_not_created_by_the_check(tmp_path) -> None:
    from jlo_msgs_py.atomic import check_output_dir

    target = tmp_path / "new" / "deeper"
    assert check_output_dir(target) == target
    assert not (tmp_path / "new").exists() and list(tmp_path.iterdir()) == []


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def http_server():
    """A real ``python -m http.server`` on loopback: it listens and waits for a request."""
    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "http.server", str(port), "--bind", "127.0.0.1"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert proc.stdout is not None
        proc.stdout.readline()  # "Serving HTTP on 127.0.0.1 port ..." once it listens
        yield f"tcp://127.0.0.1:{port}"
    finally:
        proc.terminate()
        proc.wait()


@pytest.fixture
def garbage_server():
    """A server that answers every connection with bytes that are no Dask frames."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    stop = threading.Event()

    def serve() -> None:
        srv.settimeout(0.2)
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except OSError:
                continue
            with conn:
                conn.sendall(b"\xff" * 64 + b"SSH-2.0-OpenSSH_9.2\r\n")

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    try:
        yield f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    finally:
        stop.set()
        t.join()
        srv.close()


def test_an_http_server_is_not_a_scheduler(http_server, monkeypatch) -> None:
    monkeypatch.setattr(dask_endpoint, "CONNECT_TIMEOUT_S", 1.5)  # the deadline the check keeps
    with pytest.raises(dask_endpoint.SchedulerError, match="sent nothing.*not a Dask scheduler"):
        dask_endpoint.probe_scheduler(http_server)


def test_a_server_answering_garbage_is_not_a_scheduler(garbage_server) -> None:
    with pytest.raises(dask_endpoint.SchedulerError, match="not in Dask's protocol"):
        dask_endpoint.probe_scheduler(garbage_server)


def test_a_closed_port_is_one_line_and_exit_2_before_anything_heavy(tmp_path) -> None:
    """The real executable: one line, exit 2, nothing written, and the check comes before the
    offline core is imported (the output names the address, not a run)."""
    port = _free_port()  # nothing listens there any more
    out = tmp_path / "out"
    exe = Path(sys.executable).parent.parent / "lib" / "jlo_controller" / "experiment"
    r = subprocess.run([str(exe), "robustness", "--offline-only", "--short", "--scheduler",
                        f"tcp://127.0.0.1:{port}", "-o", str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r
    lines = (r.stdout + r.stderr).strip().splitlines()
    assert len(lines) == 1 and f"127.0.0.1:{port}" in lines[0] and "Traceback" not in r.stderr, r
    assert not out.exists()

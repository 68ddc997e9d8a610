"""CSV torque profiles (``shape: csv``): reading ``time_s,torque_nm`` files and the piecewise
polynomial :func:`jlo_controller.core.reference_shapes.reference_value` evaluates (pure, no rclpy)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..errors import TorqueReferenceError


def read_profile_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(time_s, torque_nm) from a CSV of ``time_s,torque_nm`` rows; header and '#' comments allowed."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise TorqueReferenceError(f"cannot read reference profile {p}: {exc.strerror}") from None
    rows: list[tuple[float, float]] = []
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip() or row[0].strip().startswith("#"):
            continue
        try:
            rows.append((float(row[0]), float(row[1])))
        except (ValueError, IndexError):
            if not rows and lineno == 1:
                continue  # header line
            raise TorqueReferenceError(f"{p}:{lineno}: expected 'time_s,torque_nm', got {','.join(row)!r}") from None
    if len(rows) < 2:
        raise TorqueReferenceError(f"{p}: a reference profile needs at least 2 rows, found {len(rows)}")
    data = np.array(rows)
    if not np.all(np.isfinite(data)):
        raise TorqueReferenceError(f"{p}: the profile contains NaN or inf")
    if np.any(np.diff(data[:, 0]) <= 0.0):
        i = int(np.argmax(np.diff(data[:, 0]) <= 0.0))
        raise TorqueReferenceError(f"{p}: time must increase strictly from row to row (rows {i + 1} and {i + 2} "
                                   f"of the data: {data[i, 0]} s, {data[i + 1, 0]} s)")
    return data[:, 0].copy(), data[:, 1].copy()


def table_coefficients(times: np.ndarray, torques: np.ndarray, interpolation: str) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise polynomial (breaks, coefs[n, 4]) through the samples, as :func:`_table_value` reads it."""
    x = np.ascontiguousarray(times, dtype=float)
    y = np.ascontiguousarray(torques, dtype=float)
    coefs = np.zeros((x.size - 1, 4))
    if interpolation == "cubic" and x.size >= 4:
        from scipy.interpolate import CubicSpline

        coefs = np.ascontiguousarray(CubicSpline(x, y, bc_type="not-a-knot").c.T)
    else:
        coefs[:, 2] = np.diff(y) / np.diff(x)
        coefs[:, 3] = y[:-1]
    return x, coefs

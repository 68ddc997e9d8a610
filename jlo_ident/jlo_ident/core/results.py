"""Result objects of the fits: parameters, per-fold errors, success and a message.

A fit never returns a bare tuple: every fit returns a :class:`FitResult`, so the command-line
tool, the report and the tests read the same fields. Data a fit cannot use is refused *before*
fitting with a :class:`jlo_ident.errors.DataError` naming the reason (too short, no excitation,
saturated, NaN); an optimizer that does not converge, or ends at one of its bounds, gives
``success=False`` and its message, and ``identify`` then writes no parameter file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class FoldError:
    """NRMSE (normalized by the measured range, Sec. 4.2) of one cross-validation fold."""

    fold: int
    estimation_nrmse: float
    validation_nrmse: float


@dataclass
class FitResult:
    """One fitted model.

    ``params`` holds the model's parameters under their names in the plant parameter file
    (``jlo_model.params``), SI units. ``fit_error`` is the model's figure of merit: the cost V of
    Eq. 3.9 for the motor models, the mean estimation NRMSE for the stiffness and friction models.
    ``details`` holds arrays for the report's plots (not part of the result's contract).
    """

    name: str
    success: bool
    message: str
    params: dict[str, Any] = field(default_factory=dict)
    fit_error: float | None = None
    folds: tuple[FoldError, ...] = ()
    warnings: tuple[str, ...] = ()
    details: dict[str, Any] = field(default_factory=dict, repr=False)
    # a fit that ran but whose model a stated criterion does not support (the 3rd pole of Eq. 3.5
    # without a significant drop of Eq. 3.9's cost): why; its parameters are not written
    rejected: str | None = None

    @property
    def failed(self) -> bool:
        """Not usable and not a model-selection outcome: the identification must not write it."""
        return not self.success and self.rejected is None

    @property
    def mean_estimation_nrmse(self) -> float | None:
        if not self.folds:
            return None
        return sum(f.estimation_nrmse for f in self.folds) / len(self.folds)

    @property
    def mean_validation_nrmse(self) -> float | None:
        if not self.folds:
            return None
        return sum(f.validation_nrmse for f in self.folds) / len(self.folds)

    def summary(self) -> dict[str, Any]:
        """Plain, YAML-friendly summary (no arrays)."""
        out: dict[str, Any] = {"name": self.name, "success": self.success, "message": self.message,
                               "params": {k: _plain(v) for k, v in self.params.items()}}
        if self.fit_error is not None:
            out["fit_error"] = float(self.fit_error)
        if self.folds:
            out["folds"] = [{"fold": f.fold, "estimation_nrmse": float(f.estimation_nrmse),
                             "validation_nrmse": float(f.validation_nrmse)} for f in self.folds]
            out["mean_estimation_nrmse"] = float(self.mean_estimation_nrmse)  # type: ignore[arg-type]
            out["mean_validation_nrmse"] = float(self.mean_validation_nrmse)  # type: ignore[arg-type]
        if self.warnings:
            out["warnings"] = list(self.warnings)
        if self.rejected:
            out["rejected"] = self.rejected
        return out


def _plain(v: Any) -> Any:
    if isinstance(v, (tuple, list)):
        return [_plain(x) for x in v]
    if hasattr(v, "item"):
        return v.item()
    return v

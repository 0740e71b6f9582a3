"""The covariances of the problems the compiled refinement solved, each computed when it is
first read.

Per problem the refinement (``_kernel_refine``) keeps the 6 x 6 covariance Q of its
parameters (the rotation increment and the projection centre) with the corners in the photo
frame and the rotation: 42 numbers. Every output covariance is J Q J^T for that output's
Jacobian J (the model points of eq. 5, the distance ratios of eq. 4, omega-phi-kappa; the
projection centre's is a block of Q), 180 numbers a problem, 144 of them the model points'.
Written out for a batch of 100,000 they were 168 MB at every call, read by few callers.
:class:`KernelCovariances` is the mapping ``OrientationResult.covariance`` of such a batch:
its keys are there from the start, and each value is computed (the C function
``_direct.covariances``, the same arithmetic as before) the first time it is read, then
kept. Rows refined by the numpy engine instead (``_refine_stage``) are put over the
computed rows; a reshape to the batch's leading shape is applied when the value is made.
"""

from __future__ import annotations

from collections.abc import ItemsView, Iterator, Mapping, MutableMapping, ValuesView
from typing import Any

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.parallelogram import _kernel_refine as kr
from photogeom.parallelogram._result_parts import DictCopies

__all__ = ["KernelCovariances", "own_covariances", "put_rows", "shaped_covariances"]

#: rows refined elsewhere: (the rows, their values) in the order they were given
_Rows = list[tuple[NDArray[np.intp], FloatArray]]


class KernelCovariances(DictCopies, MutableMapping[str, FloatArray]):
    """name -> covariance (n, *shape) of the compiled refinement's rows ``extra`` (n, N_REF),
    made on first read; other names (set as for a dict) are kept as given.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.parallelogram import _kernel_refine as kr
    >>> cov = KernelCovariances(np.full((3, kr.N_REF), np.nan))  # rows it did not finish
    >>> list(cov) == list(kr.COVARIANCE_NAMES), cov.made()
    (True, [])
    >>> cov.assign("projection_centre", np.array([1]), np.eye(3)[None])
    >>> cov["projection_centre"][:, 0, 0].tolist(), cov.made()
    ([nan, 1.0, nan], ['projection_centre'])
    """

    def __init__(
        self,
        extra: FloatArray,
        lead: tuple[int, ...] | None = None,
        rows: dict[str, _Rows] | None = None,
    ) -> None:
        self._extra = extra
        self._lead = lead  # the batch's leading shape, or None for n first
        self._rows: dict[str, _Rows] = {} if rows is None else rows
        self._values: dict[str, FloatArray | None] = dict.fromkeys(kr.COVARIANCE_NAMES)

    def _make(self, names: list[str]) -> None:
        """The values of ``names`` (not yet made), in one pass over the rows."""
        for name, a in kr.output_covariances(self._extra, names).items():
            for rows, values in self._rows.pop(name, ()):
                a[rows] = values
            self._values[name] = a if self._lead is None else _reshaped(a, self._lead)

    def __getitem__(self, name: str) -> FloatArray:
        value = self._values[name]
        if value is None:
            self._make([name])
            value = self._values[name]
        assert value is not None
        return value

    def _all(self) -> dict[str, FloatArray]:
        """Every value, those not yet made made together."""
        missing = [k for k, v in self._values.items() if v is None]
        if missing:
            self._make(missing)
        return self._values  # type: ignore[return-value]  # every value made

    def values(self) -> ValuesView[FloatArray]:
        """The values, all made at once (one pass over the rows)."""
        return self._all().values()

    def items(self) -> ItemsView[str, FloatArray]:
        """The items, all made at once (one pass over the rows)."""
        return self._all().items()

    def __setitem__(self, name: str, value: FloatArray) -> None:
        self._values[name] = value
        self._rows.pop(name, None)

    def __delitem__(self, name: str) -> None:
        del self._values[name]
        self._rows.pop(name, None)

    def __contains__(self, name: object) -> bool:
        """Whether ``name`` is a key, without making its value (Mapping's would)."""
        return name in self._values

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def made(self) -> list[str]:
        """The names whose values exist (computed, or set)."""
        return [k for k, v in self._values.items() if v is not None]

    def assign(self, name: str, rows: NDArray[np.intp], values: FloatArray) -> None:
        """``self[name][rows] = values`` for n-first values (rows refined elsewhere), without
        computing the others' values before they are read."""
        if self._lead is not None:
            raise ValueError("assign: the covariances are shaped to the batch already")
        value = self._values[name]
        if value is None:
            self._rows.setdefault(name, []).append((rows, values))
        else:
            value[rows] = values

    def shaped(self, lead: tuple[int, ...]) -> KernelCovariances:
        """The same covariances, each of shape (*lead, *shape) (made when first read)."""
        rows = {name: list(given) for name, given in self._rows.items()}
        out = KernelCovariances(self._extra, lead, rows)
        out._values = {
            k: None if v is None else _reshaped(v, lead) for k, v in self._values.items()
        }
        return out

    def __repr__(self) -> str:
        return repr(dict(self._all()))

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled as the plain dict of its values (all made)."""
        return dict, (dict(self._all()),)


def _reshaped(a: FloatArray, lead: tuple[int, ...]) -> FloatArray:
    """n-first ``a`` (n, ...) as (*lead, ...); unchanged when lead is (n,)."""
    return a if len(lead) == 1 else a.reshape((*lead, *a.shape[1:]))


def put_rows(
    covariance: MutableMapping[str, FloatArray],
    name: str,
    rows: NDArray[np.intp],
    values: FloatArray,
    n: int,
) -> None:
    """``covariance[name][rows] = values`` (n-first), the array made full of NaN if new; a
    name the compiled refinement gives is not computed for it."""
    if isinstance(covariance, KernelCovariances) and name in covariance:
        covariance.assign(name, rows, values)
        return
    if name not in covariance:
        covariance[name] = np.full((n, *values.shape[1:]), np.nan)
    covariance[name][rows] = values


def shaped_covariances(
    covariance: Mapping[str, FloatArray], lead: tuple[int, ...]
) -> MutableMapping[str, FloatArray]:
    """The covariances of a batch, n first, as (*lead, ...): the compiled refinement's still
    made when first read."""
    if isinstance(covariance, KernelCovariances):
        return covariance.shaped(lead)
    return {k: _reshaped(v, lead) for k, v in covariance.items()}


def own_covariances(covariance: Mapping[str, FloatArray]) -> MutableMapping[str, FloatArray]:
    """A result's own mapping of ``covariance``: a copy, but the compiled refinement's, whose
    values are made when first read, as it is."""
    return covariance if isinstance(covariance, KernelCovariances) else dict(covariance)

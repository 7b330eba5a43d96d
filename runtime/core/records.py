"""Unpack the flat record vectors of the generated ``*_record`` functions by name."""

from __future__ import annotations

import numpy as np


def record_slices(layout: list[dict]) -> dict[str, tuple[slice, tuple[int, ...]]]:
    """Name -> (slice into the record vector, its shape there) from a manifest record layout."""
    out, off = {}, 0
    for entry in layout:
        shape = tuple(entry["record_shape"])
        n = int(np.prod(shape))
        out[entry["name"]] = (slice(off, off + n), shape)
        off += n
    return out


def unpack(layout: list[dict], records: np.ndarray) -> dict[str, np.ndarray]:
    """Records ``(T, n_record)`` (or one ``(n_record,)``) -> arrays by name.

    A per-agent ``(k, N)`` signal becomes ``(T, N, k)`` (``(T, N)`` when k = 1); a shared
    ``(k,)`` signal becomes ``(T, k)``.
    """
    single = records.ndim == 1
    rec = np.atleast_2d(records)
    out = {}
    for name, (sl, shape) in record_slices(layout).items():
        block = rec[:, sl]
        if len(shape) == 2:
            block = block.reshape(rec.shape[0], shape[1], shape[0])  # column-major (k, N)
            if shape[0] == 1:
                block = block[:, :, 0]
        out[name] = block[0] if single else block
    return out

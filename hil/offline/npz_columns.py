"""An .npz written from arrays that grow a few rows at a time, never held whole.

`np.savez_compressed` takes whole arrays; a dataset from a night of logs does
not fit in memory as one. Here each array's rows go to a temporary file as
they come, and the .npz is built at the end: a zip member per array, its
.npy header (the row count is known by then) followed by the spooled bytes,
deflated as savez_compressed does. np.load reads it like any other .npz.
"""

from __future__ import annotations

import shutil
import tempfile
import zipfile
from typing import IO

import numpy as np

COPY_BYTES = 1 << 22


class NpzColumns:
    """Named arrays built by appending rows (the first append fixes each
    array's dtype and row shape)."""

    def __init__(self) -> None:
        self._files: dict[str, IO[bytes]] = {}
        self._kinds: dict[str, tuple[np.dtype, tuple[int, ...]]] = {}
        self._rows: dict[str, int] = {}

    def append(self, name: str, rows: np.ndarray) -> None:
        rows = np.ascontiguousarray(rows)
        kind = self._kinds.setdefault(name, (rows.dtype, rows.shape[1:]))
        if (rows.dtype, rows.shape[1:]) != kind:
            raise ValueError(
                f"{name}: rows of {rows.dtype} {rows.shape[1:]}, the array is of"
                f" {kind[0]} {kind[1]}"
            )
        if name not in self._files:
            self._files[name] = tempfile.TemporaryFile()
            self._rows[name] = 0
        self._files[name].write(rows.tobytes())
        self._rows[name] += len(rows)

    def rows(self, name: str) -> int:
        return self._rows.get(name, 0)

    def write(self, out: IO[bytes], whole: dict[str, np.ndarray]) -> None:
        """The .npz: every appended array, then the small `whole` ones."""
        with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as z:
            for name, spool in self._files.items():
                dtype, shape = self._kinds[name]
                header = {
                    "descr": np.lib.format.dtype_to_descr(dtype),
                    "fortran_order": False,
                    "shape": (self._rows[name], *shape),
                }
                with z.open(f"{name}.npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array_header_1_0(member, header)
                    spool.seek(0)
                    shutil.copyfileobj(spool, member, COPY_BYTES)
            for name, array in whole.items():
                with z.open(f"{name}.npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)

    def close(self) -> None:
        for spool in self._files.values():
            spool.close()
        self._files.clear()

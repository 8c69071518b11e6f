"""An .npz rewritten with some members changed, added or removed: how the
agent-file tests build a damaged file from a good one."""

from pathlib import Path

import numpy as np


def rewritten(source: Path, dest: Path, **changes) -> Path:
    """`source`'s members with `changes` applied (None removes a member), saved as `dest`."""
    with np.load(source) as z:
        data = {k: z[k] for k in z.files}
    data.update(changes)
    for key in [k for k, v in changes.items() if v is None]:
        del data[key]
    np.savez(dest, **data)
    return dest

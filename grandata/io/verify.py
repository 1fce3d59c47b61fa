"""Every writing verb ends by validating what it wrote (issue 21, item 5).

:func:`validate_written` runs :func:`grandata.schema.validate` on a file just written to its
temporary name, before the atomic rename puts it in place: a file its schema refuses is
never put in place (the caller's :func:`grandata.io.atomic.atomic_output` removes the
temporary), so no verb exits 0 with an output that ``grandata validate`` rejects. The raw
run writer (``simulate``, ``ingest``) and :func:`grandata.io.write_dataset` (``measures``,
``models``, ``events``, ``sweep``) call it; ``export`` writes other formats.
"""
from __future__ import annotations

import os

from grandata.schema import SchemaError, validate

__all__ = ["validate_written"]


def validate_written(tmp: str | os.PathLike, final: str | os.PathLike) -> None:
    """Validate ``tmp`` (every frame) before it is renamed to ``final``.

    Raises
    ------
    SchemaError
        Naming ``final``, the variable and the fault, and saying nothing was written.
    """
    try:
        validate(tmp, full=True).close()
    except SchemaError as exc:
        raise SchemaError(f"not written: what would have been written is invalid "
                          f"({exc.fault})", file=final, variable=exc.variable) from None

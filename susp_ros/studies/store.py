"""The sweep's Parquet file: one row per run, and the inputs, grid and config in its schema metadata."""

from __future__ import annotations

import json
import os
from pathlib import Path

from susp_ros.errors import UserError

META_KEY = b"susp_ros.sweep"  # Parquet schema metadata: the inputs, the grid, the config


def write_parquet(rows: list[dict], path: Path, meta: dict) -> None:
    """The rows as a Parquet file (through a temporary file: a failure leaves nothing)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns: dict[str, None] = {}
    for r in rows:
        columns.update(dict.fromkeys(r))
    table = pa.Table.from_pylist([{c: r.get(c) for c in columns} for r in rows])
    table = table.replace_schema_metadata({META_KEY: json.dumps(meta).encode()})
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def read_sweep(path: str | Path) -> tuple[list[dict], dict]:
    """(rows, metadata) of a sweep's Parquet file; UserError for a file that is not one."""
    import pyarrow.parquet as pq

    path = Path(path)
    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: not a readable Parquet file ({' '.join(str(exc).split())[:160]})") from None
    raw = (table.schema.metadata or {}).get(META_KEY)
    if raw is None:
        raise UserError(f"{path}: not a susp_ros sweep (no {META_KEY.decode()} metadata)")
    return table.to_pylist(), json.loads(raw)

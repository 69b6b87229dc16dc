"""The parameter tables as Markdown: ``python -m susp_ros.params_table [model|nodes]``.

``model``: every model parameter (``group.key``, shipped value, unit, rule, description) from
:func:`susp_ros.model.params.markdown_table`; ``nodes``: every node parameter (node, name,
default, whether it may change at runtime, description and rule) from
:func:`susp_ros.ros.runtime.parameters.node_markdown_table`. Both are rendered from the rules the
loader and the nodes apply, so the docs cannot drift from the code. Without an argument,
both tables, the model's first.
"""

from __future__ import annotations

import sys

from susp_ros.apps.cli import ArgumentParser, user_errors
from susp_ros.model.params import load_params, markdown_table


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m susp_ros.params_table", description=__doc__.splitlines()[0])
    ap.add_argument("table", nargs="?", choices=("model", "nodes"), help="one table only (default: both)")
    ap.add_argument("--config", help="params file whose values the model table shows (default: config/params.yaml)")
    args = ap.parse_args(argv)
    with user_errors():
        tables = []
        if args.table in (None, "model"):
            tables.append(markdown_table(load_params(args.config)))
        if args.table in (None, "nodes"):
            from susp_ros.ros.runtime.parameters import node_markdown_table  # rclpy: only for the node table

            tables.append(node_markdown_table())
        sys.stdout.write("\n\n".join(tables) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""``python -m susp_ros.report --recover BAG...``: repair bags whose recorder was killed.

The repair itself is :func:`susp_ros.bag.recover.recover_bag`; this is the command's side of it.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator

from susp_ros.bag.recover import recover_bag


def recover_bags(bags: Iterable[str | os.PathLike[str]], *, force: bool = False) -> Iterator[str]:
    """Recover each bag in turn, yielding its one-line summary (:meth:`Recovery.summary`) as it is done.

    Raises :class:`susp_ros.bag.reader.BagError` (one line) at the first bag that cannot be
    recovered; the bags before it are done (and their lines yielded).
    """
    for bag in bags:
        yield recover_bag(bag, force=force).summary()

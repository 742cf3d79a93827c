"""Suite-wide collection order.

``make test`` runs the files on two workers, each file whole on one worker (``--dist
loadfile``). A worker takes the next file when it finishes one, so a long file that comes last
leaves the other worker idle; the longest files (measured with ``--durations``: the NMPC and
oracle closed loops, the filters on the lap, the CLI's runs of every scenario) go first.
"""

from __future__ import annotations

from pathlib import Path

import pytest

#: Test files in the order they are started, longest first; every other file follows in
#: the usual (alphabetical) order.
LONGEST_FIRST = (
    "test_cueing_nmpc_cues.py",
    "test_oracle.py",
    "test_cueing_nmpc_lap.py",
    "test_cueing_filters_closed_loop.py",
    "test_cueing_nmpc.py",
    "test_cli.py",
    "test_cueing_lmpc.py",
    "test_server_loop.py",
    "test_server_pipeline.py",
    "test_study.py",
)


def pytest_collection_modifyitems(session, config, items):
    here = Path(__file__).parent
    missing = [name for name in LONGEST_FIRST if not (here / name).exists()]
    if missing:
        raise pytest.UsageError(f"tests/conftest.py LONGEST_FIRST names missing files: {missing}")
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    # sorted() is stable: the order within a file, and of the unranked files, is kept
    items[:] = sorted(items, key=lambda item: rank.get(item.path.name, len(rank)))

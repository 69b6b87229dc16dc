"""Fixtures shared by the tests: the shipped parameters and a plant built from them; every temporary
folder of a test session under that session's pytest folder."""

from __future__ import annotations

import os
import tempfile

import pytest

from susp_ros.model.params import load_params
from susp_ros.model.plant import Plant


@pytest.fixture(scope="session", autouse=True)
def session_temporary_folder(tmp_path_factory):
    """The temporary folders the tests and the processes they start make (a graph's node logs, the
    logs ``run`` keeps for a failed run, bags, CasADi's compiled code) go under this session's
    pytest folder (``TMPDIR`` for the processes, ``tempfile.tempdir`` here), which pytest prunes to
    the last three sessions', instead of straight into /tmp, where nothing removes them."""
    folder = tmp_path_factory.mktemp("tmp", numbered=False)
    saved_env, saved_cache = os.environ.get("TMPDIR"), tempfile.tempdir
    os.environ["TMPDIR"] = str(folder)
    tempfile.tempdir = str(folder)
    yield folder
    tempfile.tempdir = saved_cache
    if saved_env is None:
        os.environ.pop("TMPDIR", None)
    else:
        os.environ["TMPDIR"] = saved_env


@pytest.fixture(scope="module")
def params():
    return load_params()


@pytest.fixture(scope="module")
def plant(params):
    return Plant(params)

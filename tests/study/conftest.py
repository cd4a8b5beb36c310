"""Fixtures of the study tests: the pinned code version, a real dask cluster torn down."""
import os

import pytest

from study_helpers import Cluster


@pytest.fixture(scope="session")
def pinned_env():
    """The environment of every study process, with the code version pinned: the sources of
    this shared tree may be edited while a test runs, and a run's key must not change under it."""
    from csad_bringup.study_run import code_version
    env = dict(os.environ, CSAD_STUDY_CODE_VERSION=code_version(), PYTHONUNBUFFERED="1")
    return env


@pytest.fixture
def cluster(tmp_path, pinned_env):
    c = Cluster(tmp_path, pinned_env)
    try:
        yield c
    finally:
        c.close()



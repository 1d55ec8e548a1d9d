"""Fixtures of the app's API tests: one small illuminated planning session
on disk per test module, copied for each test and served with its token."""

import shutil

import pytest

import udqd
from udqd.session import DesignSession


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A small illuminated planning session on disk (copied per test)."""
    d = tmp_path_factory.mktemp("base")
    s = DesignSession(udqd.tasks.PathPlanning(), seed=1, n_init=300)
    s.illuminate(150, progress=False)
    s.save(d)
    return d


@pytest.fixture()
def app(saved, tmp_path):
    """``(client, service)`` over a fresh copy of ``saved``."""
    from udqd.ui.service import SessionService
    from ui_client import client_for

    shutil.copytree(saved, tmp_path / "s")
    svc = SessionService(DesignSession.load(tmp_path / "s"), tmp_path / "s", task_name="planning")
    yield client_for(svc), svc
    svc.wait(60)

"""Test set-up shared by every test: loopback-only DDS, the ament prefix, a distinct ROS domain per test."""
from __future__ import annotations

import itertools
import os
import sys

import pytest

# Network rule: DDS must never send discovery traffic off loopback here.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
os.environ.setdefault("MPLBACKEND", "Agg")

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.path.join(os.path.dirname(REPO), "shared")
_counter = itertools.count()


def _worker_index() -> int:
    wid = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    return int(wid[2:]) if wid.startswith("gw") and wid[2:].isdigit() else 0


@pytest.fixture
def ros_domain(monkeypatch) -> int:
    """A ROS_DOMAIN_ID no other concurrently running test uses (Fast DDS accepts 0..232).

    xdist workers get disjoint blocks of 100; the PID offset keeps concurrent pytest runs apart.
    """
    dom = 1 + (_worker_index() % 2) * 100 + (os.getpid() + next(_counter)) % 100
    monkeypatch.setenv("ROS_DOMAIN_ID", str(dom))
    return dom


@pytest.fixture(scope="session")
def repo() -> str:
    return REPO


@pytest.fixture(scope="session")
def shared_dir() -> str:
    if not os.path.isdir(SHARED):
        pytest.skip("../shared not present")
    return SHARED


def pytest_collection_modifyitems(items):
    """Tests that share a module-scoped fixture of their module run in one xdist worker (--dist loadgroup), so
    the fixture is computed once, not once per worker (a diagnosis or a lesson takes minutes)."""
    for item in items:
        if item.get_closest_marker("xdist_group") is not None:
            continue
        info = getattr(item, "_fixtureinfo", None)
        defs = info.name2fixturedefs.values() if info is not None else ()
        if any(fd[-1].scope == "module" and fd[-1].baseid == item.parent.nodeid for fd in defs if fd):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))

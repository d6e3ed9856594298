"""DCSFLOW_THREADS: the plugins' pools and OpenCV held to a farm worker's share of threads."""

import threading
from concurrent.futures import ThreadPoolExecutor

import cv2
import pytest

from dcsflow.face import threads


def test_no_budget_is_a_pool_of_what_was_asked(monkeypatch):
    monkeypatch.delenv(threads.ENV, raising=False)
    assert threads.budget() is None
    pool = threads.pool(2, "t")
    assert isinstance(pool, ThreadPoolExecutor) and pool._max_workers == 2


def test_one_thread_runs_the_work_where_it_is_asked_and_holds_opencv(monkeypatch):
    monkeypatch.setenv(threads.ENV, "1")
    before = cv2.getNumThreads()
    try:
        pool = threads.pool(2, "t")
        assert list(pool.map(lambda _: threading.get_ident(), range(3))) == [threading.get_ident()] * 3
        assert cv2.getNumThreads() == 1
        with pytest.raises(ZeroDivisionError):
            pool.submit(lambda: 1 / 0).result()
    finally:
        cv2.setNumThreads(before)


def test_a_budget_caps_the_pool(monkeypatch):
    monkeypatch.setenv(threads.ENV, "3")
    before = cv2.getNumThreads()
    try:
        assert threads.pool(2, "t")._max_workers == 2 and threads.pool(8, "t")._max_workers == 3
    finally:
        cv2.setNumThreads(before)


@pytest.mark.parametrize("value", ["0", "-2", "two"])
def test_a_budget_that_is_not_a_count_is_named(monkeypatch, value):
    monkeypatch.setenv(threads.ENV, value)
    with pytest.raises(ValueError, match=f"DCSFLOW_THREADS={value!r}"):
        threads.budget()

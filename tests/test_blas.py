"""coaxflow.blas: BLAS on one thread with a kept threadpoolctl controller (issue 25)."""

import sys

from threadpoolctl import threadpool_info

from coaxflow import blas


def _threads():
    return {d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"}


def test_one_thread_inside_and_the_old_count_after():
    before = _threads()
    with blas.one_blas_thread():
        assert _threads() == {1}
        with blas.one_blas_thread():  # nested: still one, and the outer limit survives the inner exit
            assert _threads() == {1}
        assert _threads() == {1}
    assert _threads() == before


def test_the_controller_is_kept_until_a_module_is_imported(monkeypatch):
    with blas.one_blas_thread():
        pass
    kept = blas._controller()
    assert blas._controller() is kept  # nothing imported: the same one, no new scan of the libraries
    monkeypatch.setitem(sys.modules, "coaxflow_test_new_module", object())
    fresh = blas._controller()
    assert fresh is not kept  # a new import may have loaded a BLAS: made anew
    assert blas._controller() is fresh
    with blas.one_blas_thread():
        assert _threads() == {1}

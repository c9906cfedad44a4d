"""dm_control's own suite tests (``dm_control/suite/suite_test.py``, unchanged) on our loader.

``suite_test`` reads ``from dm_control import suite`` at import and calls ``suite.load``,
``suite.ALL_TASKS`` and the rest at run time, so it is imported from its installed file with a
stand-in ``dm_control.suite`` that exposes ``odin_mj.tasks.suite``'s loader and task tables.
The real ``dm_control.suite`` is put back as soon as the import is done: only ``suite_test``'s
own module global keeps pointing at the stand-in. pytest collects ``SuiteTest`` (an absltest
``parameterized.TestCase``) from this module, every test on every task of ours, as dm_control
wrote it. Every test passes on both tasks.
"""

from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path

import dm_control

from odin_mj.tasks import suite as odin_suite

_SUITE_NAMES = ("load", "ALL_TASKS", "TASKS_BY_DOMAIN", "BENCHMARKING", "REWARD_VIZ")
_SENTINEL = object()


def _suite_test_module() -> types.ModuleType:
    """dm_control's ``suite_test`` module, its ``suite`` being ours."""
    path = Path(dm_control.__file__).resolve().parent / "suite" / "suite_test.py"
    shim = types.ModuleType("dm_control.suite")
    shim.__doc__ = "odin_mj.tasks.suite, as dm_control.suite for dm_control's suite tests."
    for name in _SUITE_NAMES:
        setattr(shim, name, getattr(odin_suite, name))
    saved_module = sys.modules.get("dm_control.suite", _SENTINEL)
    saved_attr = getattr(dm_control, "suite", _SENTINEL)
    sys.modules["dm_control.suite"] = shim
    dm_control.suite = shim
    try:
        spec = importlib.util.spec_from_file_location("_odin_dm_control_suite_test", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        if saved_module is _SENTINEL:
            sys.modules.pop("dm_control.suite", None)
        else:
            sys.modules["dm_control.suite"] = saved_module
        if saved_attr is _SENTINEL:
            del dm_control.suite
        else:
            dm_control.suite = saved_attr
    return module


_suite_test = _suite_test_module()


class SuiteTest(_suite_test.SuiteTest):
    """dm_control's ``SuiteTest``, every test as it wrote it, on our tasks; pytest collects it
    here."""


def test_the_real_dm_control_suite_is_back() -> None:
    """The stand-in is gone from ``sys.modules`` and the package once suite_test is loaded."""
    import dm_control.suite as real

    assert real is sys.modules["dm_control.suite"]
    assert hasattr(real, "_DOMAINS")  # dm_control's own loader, not ours
    assert _suite_test.suite.load is odin_suite.load

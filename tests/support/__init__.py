"""Helpers shared by the test modules: world builders, ray casters, message writers and paths.

Not a test module (pytest collects only ``tests/test_*.py``); things that need setup or a skip live
as fixtures in ``tests/conftest.py`` instead, and no test module imports another one or conftest."""

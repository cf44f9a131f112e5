"""Fixtures of the fault, load and fuzz tests: the integration tests' router, client, root,
launcher and recording fixtures, imported (not copied) from ``tests/integration/conftest.py``,
plus the helpers of ``tests/integration/svc_helpers.py`` on the import path."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

_INTEGRATION = Path(__file__).resolve().parents[1] / "integration"
_HERE = Path(__file__).resolve().parent
for _p in (_INTEGRATION, _HERE):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))


def _load_integration_conftest():  # type: ignore[no-untyped-def]
    name = "integration_conftest_for_faults"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, _INTEGRATION / "conftest.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


_integration = _load_integration_conftest()

router = _integration.router
client = _integration.client
root = _integration.root
watch = _integration.watch
launcher = _integration.launcher
short_recording = _integration.short_recording

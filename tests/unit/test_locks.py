"""The two lock files agree: the image's runtime pins are exactly what the test venv runs."""

import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _pins(name: str) -> dict[str, str]:
    pins = {}
    for line in (REPO / name).read_text().splitlines():
        if line and not line.startswith("#"):
            pkg, _, version = line.partition("==")
            assert version, f"{name}: {line!r} is not pinned"
            pins[pkg.lower().replace("_", "-")] = version
    return pins


def test_dev_lock_pins_every_runtime_package_to_the_same_version():
    runtime, dev = _pins("requirements.lock"), _pins("requirements-dev.lock")
    assert {k: dev.get(k) for k in runtime} == runtime


def test_every_declared_dependency_is_in_the_runtime_lock():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    runtime = _pins("requirements.lock")
    for req in project["dependencies"]:
        name = req.split("=")[0].split("<")[0].split(">")[0].strip().lower()
        assert name in runtime, name

"""The simulator version changes with the simulator's source and presets."""

from pathlib import Path

from anytimefusion.sim import sim_version
from anytimefusion.sim.version import package_digest


def test_version_is_a_stable_digest():
    v = sim_version()
    assert len(v) == 12 and int(v, 16) >= 0
    assert sim_version() == v


def test_digest_follows_file_content(tmp_path: Path):
    d = tmp_path / "pkg"
    d.mkdir()
    (d / "a.py").write_text("x = 1\n")
    first = package_digest(d)
    (d / "a.py").write_text("x = 2\n")
    assert package_digest(d) != first
    (d / "a.py").write_text("x = 1\n")
    assert package_digest(d) == first
    (d / "notes.txt").write_text("ignored")
    assert package_digest(d) == first

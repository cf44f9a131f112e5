"""The direction of dependencies, checked by walking the imports of every core module.

* the functional core never imports Zenoh or the service shells;
* the algorithm modules never import ground truth (only evaluation and the simulator may).
"""

import ast
from pathlib import Path

CORE = Path(__file__).resolve().parents[2] / "common" / "anytimefusion"
SHELL_MODULES = {"bus", "client", "settings", "cli", "commands"}
ALGORITHMS = ("calibration", "ipm", "fusion", "tracking", "baselines")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def _core_files() -> list[Path]:
    files = []
    for path in CORE.rglob("*.py"):
        top = path.relative_to(CORE).parts[0].removesuffix(".py")
        if top not in SHELL_MODULES and top != "__main__":
            files.append(path)
    return files


def test_core_never_imports_zenoh_or_services():
    offenders = []
    for path in _core_files():
        for name in _imports(path):
            if name == "zenoh" or name.startswith(("zenoh.", "services")):
                offenders.append(f"{path.relative_to(CORE)} imports {name}")
            if name.startswith("anytimefusion.") and name.split(".")[1] in SHELL_MODULES:
                offenders.append(f"{path.relative_to(CORE)} imports {name}")
    assert not offenders, offenders


def test_algorithms_never_read_ground_truth():
    offenders = []
    for path in CORE.rglob("*.py"):
        rel = path.relative_to(CORE)
        if rel.parts[0].removesuffix(".py").split("_")[0] not in ALGORITHMS:
            continue
        for name in _imports(path):
            if name.startswith(
                ("anytimefusion.io.truth", "anytimefusion.evaluation.metrics")
            ) or name in {"anytimefusion.io.recording.read_truth"}:
                offenders.append(f"{rel} imports {name}")
    assert not offenders, offenders


def test_the_walker_sees_an_offence(tmp_path):
    bad = tmp_path / "x.py"
    bad.write_text("import zenoh\nfrom anytimefusion.io.truth import GroundTruth\n")
    assert {"zenoh", "anytimefusion.io.truth"} <= _imports(bad)

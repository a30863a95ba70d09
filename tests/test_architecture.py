"""The import rules of docs/architecture.md, checked on the source."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "studio"

#: package -> packages of ours it must never import
FORBIDDEN: dict[str, tuple[str, ...]] = {
    "learn": ("skeleton", "control", "robot", "api", "ui", "pipeline", "session", "cli"),
    "control": ("skeleton", "learn", "api", "ui", "pipeline", "session", "cli"),
    "robot": ("skeleton", "learn", "control", "api", "ui", "pipeline", "session", "cli"),
    "skeleton": ("learn", "control", "robot", "api", "ui", "pipeline", "session", "cli"),
    "pipeline": ("api", "ui", "hub", "session", "sessionfile", "examples", "report", "cli"),
    "api": ("ui", "cli"),
    "ui": ("api", "cli"),
    "session": ("api", "ui", "hub", "cli"),
    "sessionfile": ("api", "ui", "hub", "cli"),
    "hub": ("api", "ui", "cli"),
    "report": ("api", "ui", "hub", "cli"),
    "video": ("api", "ui", "hub", "cli", "session", "sessionfile", "pipeline"),
}


def _studio_imports(path: Path) -> set[str]:
    """Second-level names ``X`` of every ``studio.X`` imported by a file."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        for name in names:
            parts = name.split(".")
            if parts[0] == "studio" and len(parts) > 1:
                found.add(parts[1])
    return found


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_core_packages_respect_import_rules(package: str) -> None:
    base = ROOT / package
    files = sorted(base.rglob("*.py")) if base.is_dir() else [ROOT / f"{package}.py"]
    assert files, f"studio/{package} has no modules"
    offenders = {
        str(f.relative_to(ROOT)): sorted(_studio_imports(f) & set(FORBIDDEN[package]))
        for f in files
    }
    offenders = {k: v for k, v in offenders.items() if v}
    assert not offenders, f"forbidden imports: {offenders}"


def test_no_pickle_on_outside_data() -> None:
    for f in ROOT.rglob("*.py"):
        text = f.read_text(encoding="utf-8")
        assert "allow_pickle=True" not in text, f
        assert "pickle.load" not in text, f


def _robot_names(path: Path) -> list[str]:
    """Where a file names a particular robot instead of the contract: imports of a robot
    module other than ``studio.robot.contract`` (or of the package ``studio.robot``),
    identifiers containing ``bit6naza``/``sawyer``, and strings containing ``bit6naza``,
    ``Bit6Naza`` or ``SawyerModel`` (docstrings included), as ``"line: what"``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    hits: list[str] = []
    for node in ast.walk(tree):
        line = getattr(node, "lineno", 0)
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            mods = [node.module]
        elif isinstance(node, ast.Import):
            mods = [a.name for a in node.names]
        else:
            mods = []
        hits += [
            f"{line}: import {m}"
            for m in mods
            if m.startswith("studio.robot") and m != "studio.robot.contract"
        ]
        ident = node.id if isinstance(node, ast.Name) else getattr(node, "attr", None)
        if isinstance(ident, str) and ("bit6naza" in ident.lower() or "sawyer" in ident.lower()):
            hits.append(f"{line}: {ident}")
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            words = ("bit6naza", "Bit6Naza", "SawyerModel")
            hits += [f"{line}: {w!r}" for w in words if w in node.value]
    return hits


def test_control_drives_the_robot_contract_not_a_robot() -> None:
    """``control/`` and the benchmark's baselines take a ``MobileRobot`` (robot/contract.py);
    the BIT-6NAZA is named once, as ``control.plant.DEFAULT_ROBOT``, the default loader's name."""
    files = [*sorted((ROOT / "control").rglob("*.py")), ROOT / "bench" / "baselines.py"]
    found = {str(f.relative_to(ROOT)): _robot_names(f) for f in files}
    found = {k: v for k, v in found.items() if v}
    plant = found.pop("control/plant.py", [])
    assert not found, f"control/ names a robot: {found}"
    assert len(plant) == 1 and plant[0].endswith(": 'bit6naza'"), plant
    assert '\nDEFAULT_ROBOT = "bit6naza"\n' in (ROOT / "control" / "plant.py").read_text()

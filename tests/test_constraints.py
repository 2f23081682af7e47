"""constraints.txt pins every package a fresh install of the package and its test extra gets: a new dependency
(or a new dependency of a dependency) without a pin fails here, so CI keeps installing the versions it was tested on
(regenerate with scripts/freeze_constraints.py)."""

from __future__ import annotations

import sys
from pathlib import Path

from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from freeze_constraints import closure, differences  # noqa: E402
from freeze_constraints import pinned as pins  # noqa: E402


def test_every_package_in_the_test_extras_dependency_closure_is_pinned() -> None:
    installed = {canonicalize_name(name) for name in closure(extras=("test",))}
    assert {"mujoco", "torch", "numpy", "pytest", "mkdocs-material"} <= installed  # the walk reaches deep
    missing = sorted(installed - set(pins()))
    assert not missing, f"not pinned in constraints.txt (python scripts/freeze_constraints.py): {missing}"


def test_every_pin_is_one_exact_version_without_a_local_label() -> None:
    found = pins()
    assert found["mujoco"].count(".") == 2
    assert not [name for name, version in found.items() if "+" in version or "*" in version]


def test_the_closure_follows_extras_and_markers(tmp_path, monkeypatch) -> None:
    """A requirement's extras are followed and a marker that does not hold here drops the requirement."""
    dist = tmp_path / "demo_root-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: demo-root\nVersion: 1.0\n"
                                   "Requires-Dist: pytest\n"
                                   "Requires-Dist: numpy ; extra == 'fast'\n"
                                   "Requires-Dist: mujoco ; sys_platform == 'no-such-platform'\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    plain, fast = closure("demo-root", ()), closure("demo-root", ("fast",))
    assert "pytest" in plain and "numpy" not in plain and "mujoco" not in plain
    assert set(fast) - set(plain) == {"numpy"}


def test_the_diff_names_each_package_whose_version_is_not_its_pin(monkeypatch) -> None:
    found = closure(extras=("test",))
    name = next(n for n in found if canonicalize_name(n) == "numpy")
    monkeypatch.setattr("freeze_constraints.closure", lambda extras: {**found, name: "0.1", "brand-new": "1.0"})
    lines = differences()
    assert f"{name} 0.1: pinned {pins()['numpy']}" in lines and "brand-new 1.0: not pinned" in lines

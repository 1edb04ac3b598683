"""The package imports only down the data flow and has no import cycle (see ``import_rules``)."""

from __future__ import annotations

from pathlib import Path

import pytest
from import_rules import check

import corobot_env

PACKAGE = Path(corobot_env.__file__).resolve().parent


def test_the_package_imports_only_down_the_data_flow_without_cycles() -> None:
    assert check(PACKAGE) == []


def _package(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        path = root / "pkg" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root / "pkg"


BASE = {
    "__init__.py": "",
    "core/__init__.py": "",
    "core/units.py": "M = 1.0\n",
    "worlds/__init__.py": "",
    "worlds/world.py": "from pkg.core.units import M\n",
    "envs/__init__.py": "",
    "envs/env.py": "from pkg.core.units import M\n",
    "envs/step.py": "from pkg.worlds.world import M\n",
}


def test_a_clean_planted_package_passes(tmp_path: Path) -> None:
    assert check(_package(tmp_path, BASE)) == []


@pytest.mark.parametrize(
    "planted",
    [
        "from pkg.envs.env import M\n",  # at the top of the file
        "def f():\n    from pkg.envs import env\n    return env\n",  # lazily, in a function
        "import pkg.envs.env\n",
        "from ..envs import env\n",  # relative
    ],
)
def test_an_upward_import_fails_the_check(tmp_path: Path, planted: str) -> None:
    root = _package(tmp_path, {**BASE, "worlds/world.py": BASE["worlds/world.py"] + planted})
    problems = check(root)
    assert len(problems) == 1 and "pkg.worlds.world:" in problems[0]
    assert "worlds may not import envs" in problems[0]


def test_a_type_only_upward_import_fails_too(tmp_path: Path) -> None:
    planted = (
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg.envs.env import M\n"
    )
    root = _package(tmp_path, {**BASE, "worlds/world.py": BASE["worlds/world.py"] + planted})
    assert ["worlds may not import envs" in p for p in check(root)] == [True]


def test_a_lazy_cycle_inside_a_stage_fails_but_a_type_only_one_does_not(tmp_path: Path) -> None:
    files = {
        **BASE,
        "worlds/load.py": "from pkg.worlds.world import M\n",
        "worlds/world.py": "def prior():\n    from pkg.worlds import load\n    return load\n",
    }
    assert check(_package(tmp_path / "a", files)) == [
        "import cycle: pkg.worlds.load -> pkg.worlds.world"
    ]
    files["worlds/world.py"] = (
        "import typing\nif typing.TYPE_CHECKING:\n    from pkg.worlds import load\n"
    )
    assert check(_package(tmp_path / "b", files)) == []


def test_a_module_outside_every_tier_is_reported(tmp_path: Path) -> None:
    root = _package(tmp_path, {**BASE, "extra/__init__.py": "from pkg.core.units import M\n"})
    with pytest.raises(LookupError, match="extra"):
        check(root)

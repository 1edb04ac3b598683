"""The package faces are typed: mypy sees the real classes behind the lazy re-exports."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

from corobot_env.core.lazy import type_checking_imports

ROOT = Path(__file__).resolve().parents[1]
LAZY_PACKAGES = [
    "corobot_env.fusion",
    "corobot_env.worlds",
    "corobot_env.envs",
    "corobot_env.demo",
    "corobot_env.baselines.rl",
]

SNIPPET = """
from corobot_env.envs import EnvConfig
from corobot_env.fusion import read_log
from corobot_env.worlds import load_world

world = load_world("small-test")
reveal_type(world)
reveal_type(read_log)
reveal_type(EnvConfig().control_period_s)
world.no_such_attribute()
"""


@pytest.mark.slow
def test_mypy_reports_a_wrong_attribute_on_load_world(tmp_path: Path) -> None:
    api = pytest.importorskip("mypy.api")  # a dev tool, not the project's own module
    snippet = tmp_path / "snippet.py"
    snippet.write_text(SNIPPET)
    out, err, status = api.run(
        [str(snippet), "--config-file", str(ROOT / "pyproject.toml"), "--no-error-summary"]
    )
    assert status == 1, err
    lines = out.splitlines()
    assert any('"World" has no attribute "no_such_attribute"' in line for line in lines), out
    assert any('Revealed type is "corobot_env.worlds.world.World"' in line for line in lines), out
    assert any("def (path: " in line and "SensorLog" in line for line in lines), out
    assert any('Revealed type is "float"' in line for line in lines), out


@pytest.mark.parametrize("package", LAZY_PACKAGES)
def test_every_lazy_name_resolves_and_is_listed_in_all(package: str) -> None:
    module = importlib.import_module(package)
    assert module.__file__ is not None
    table = type_checking_imports(package, Path(module.__file__).read_text(encoding="utf-8"))
    assert table, f"{package} lists no lazy re-exports"
    for name, (source, attribute) in table.items():
        assert name in module.__all__ and name in dir(module)
        assert getattr(module, name) is getattr(importlib.import_module(source), attribute)
    with pytest.raises(AttributeError, match=f"module '{package}' has no attribute 'nope'"):
        module.nope  # noqa: B018


def test_type_checking_imports_resolve_relative_imports() -> None:
    source = "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .load import f as g\n"
    assert type_checking_imports("pkg.worlds", source) == {"g": ("pkg.worlds.load", "f")}

"""pyproject.toml lists every package of the tree (conf/ as hydraulic_hop.conf), so that a wheel
holds all of it; .ci/wheel_smoke trains from such a wheel."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_pyproject_lists_every_package_and_ships_the_configs():
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    tree = {".".join(p.parent.relative_to(ROOT).parts)
            for p in (ROOT / "hydraulic_hop").rglob("__init__.py")}
    assert set(setuptools["packages"]) == tree | {"hydraulic_hop.conf"}
    assert setuptools["package-dir"] == {"hydraulic_hop.conf": "conf"}
    patterns = setuptools["package-data"]["hydraulic_hop.conf"]
    shipped = {p for pattern in patterns for p in (ROOT / "conf").glob(pattern)}
    assert shipped == set((ROOT / "conf").rglob("*.yaml"))

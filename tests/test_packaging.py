"""The wheel is what a plain ``pip install`` gets: it must hold the top-level ``recipes/``, ``transforms/`` and
``losses/`` as ``hrlfd.*`` packages and the shipped demos, and import from itself alone."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(out),
            str(ROOT),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    (path,) = out.glob("hrlfd-*.whl")
    warnings = [line for line in proc.stderr.splitlines() if "Warning" in line and "license" in line.lower()]
    assert not warnings, warnings
    return path


def test_wheel_holds_the_top_level_packages_and_demos(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {
        "hrlfd/cli.py",
        "hrlfd/recipes/hrl_discrete.py",
        "hrlfd/recipes/configs/maze.yaml",
        "hrlfd/agents/discrete.py",
        "hrlfd/run/session.py",
        "hrlfd/recipes/hrl_continuous.py",
        "hrlfd/recipes/configs/ant_maze.yaml",
        "hrlfd/recipes/configs/ant_gather.yaml",
        "hrlfd/recipes/configs/door_open_paper.yaml",
        "hrlfd/recipes/configs/door_open_standard.yaml",
        "hrlfd/recipes/configs/drawer_open_paper.yaml",
        "hrlfd/recipes/configs/drawer_open_standard.yaml",
        "hrlfd/agents/continuous.py",
        "hrlfd/tasks.py",
        "hrlfd/transforms/__init__.py",
        "hrlfd/transforms/subgoal.py",
        "hrlfd/losses/__init__.py",
        "hrlfd/losses/reachability.py",
        "hrlfd/losses/manager.py",
        "hrlfd/data/demos/maze_q3.pt",
        "hrlfd/data/demos/maze_q4.pt",
        "hrlfd/data/demos/maze_q5.pt",
    }
    assert expected <= names, sorted(expected - names)
    assert not any(n.startswith(("src/", "losses/", "transforms/", "recipes/", "tests/")) for n in names)
    metadata = next(n for n in names if n.endswith(".dist-info/METADATA"))
    text = zipfile.ZipFile(wheel).read(metadata).decode()
    assert "License-Expression: MIT" in text


def test_unpacked_wheel_imports_from_itself(wheel: Path, tmp_path: Path) -> None:
    zipfile.ZipFile(wheel).extractall(tmp_path)
    code = (
        "import hrlfd.losses, hrlfd.transforms, hrlfd.recipes.hrl_discrete\n"
        "from hrlfd.data.demo import load_demo\n"
        "demo = load_demo('maze_q4')\n"
        "print(hrlfd.losses.__file__); print(hrlfd.transforms.__file__); print(hrlfd.recipes.hrl_discrete.__file__)\n"
        "print(len(demo.states))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    *files, rows = proc.stdout.split()
    assert all(Path(f).is_relative_to(tmp_path) for f in files), files
    assert int(rows) > 0


def _fresh(code: str) -> list[str]:
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout.split()


def test_import_hrlfd_registers_the_ant_ids_without_mujoco() -> None:
    registered, mujoco = _fresh(
        "import sys, gymnasium, hrlfd\n"
        "print(all(i in gymnasium.registry for i in hrlfd.ANT_ENV_IDS), 'mujoco' in sys.modules)"
    )
    assert (registered, mujoco) == ("True", "False")


def test_public_surfaces_export_what_they_list() -> None:
    import hrlfd.envs
    import hrlfd.losses
    import hrlfd.modules
    import hrlfd.transforms

    for module in (hrlfd.losses, hrlfd.transforms, hrlfd.modules, hrlfd.envs):
        assert module.__all__
        for name in module.__all__:
            assert getattr(module, name).__module__.startswith(module.__name__)
    with pytest.raises(AttributeError, match="no attribute 'NoSuchEnv'"):
        _ = hrlfd.envs.NoSuchEnv


def test_an_env_module_loads_on_first_use_and_metaworlds_applies_its_shim() -> None:
    """``import hrlfd.envs`` loads no env module and no MuJoCo; the first ``hrlfd.envs.MetaWorldEnv`` loads
    ``hrlfd.envs.metaworld_env``, which applies every patch the pinned metaworld + mujoco need."""
    *loaded, needed, applied = _fresh(
        "import sys, hrlfd.envs; m = 'hrlfd.envs.metaworld_env'; a = (m in sys.modules, 'mujoco' in sys.modules)\n"
        "from hrlfd.envs import metaworld_compat as c\n"
        "needed = c.needed_patches()\n"
        "from hrlfd.envs import MetaWorldEnv\n"
        "print(*a, m in sys.modules, MetaWorldEnv.__module__ == m, ','.join(needed) or '-',"
        " ','.join(c.applied_patches()) or '-')"
    )
    assert loaded == ["False", "False", "True", "True"]
    assert needed != "-"  # the pinned metaworld 3.0.0 + mujoco 4 need the shim
    assert applied == needed

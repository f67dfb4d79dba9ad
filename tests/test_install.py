"""Installed, not only cloned: the built wheel, in a fresh venv outside the repository, runs
the shipped scenarios by name and reproduces the paper.

The wheel is built from this checkout (``pip wheel``; hatchling from this environment when it
has it, else pip's isolated build), installed with its dependencies into a new venv under the
temporary folder, and every command runs from a working folder there. About 70 s in all:
some 30 s to build and install (dependencies included) and 30 s for ``mgsim repro``.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from mgsim import __version__

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Installed:
    """A venv with the wheel installed and an empty working folder, both outside the repo."""

    venv: Path
    cwd: Path
    env: dict[str, str]

    def mgsim(self, *args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
        """Run the venv's ``mgsim`` console script in the working folder."""
        return _run([str(self.venv / "bin" / "mgsim"), *args], self.cwd, self.env, timeout)

    def python(self, code: str) -> str:
        """Run Python code with the venv's interpreter; its stdout, stripped."""
        proc = _run([str(self.venv / "bin" / "python"), "-c", code], self.cwd, self.env, 60)
        assert proc.returncode == 0, proc.stderr
        return proc.stdout.strip()


def _run(
    cmd: list[str], cwd: Path, env: dict[str, str], timeout: float
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False
    )


def _clean_env(tmp: Path) -> dict[str, str]:
    """This environment without anything that points Python at the repository or its venv."""
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "VIRTUAL_ENV", "PYTHONUSERBASE")
    }
    env["PYTHONNOUSERSITE"] = "1"
    env["MPLBACKEND"] = "Agg"
    env["MPLCONFIGDIR"] = str(tmp / "mplconfig")
    return env


def _checked(proc: subprocess.CompletedProcess[str], what: str) -> None:
    assert proc.returncode == 0, f"{what} failed:\n{proc.stdout}\n{proc.stderr}"


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Installed:
    """Build the wheel, make a fresh venv and install the wheel (with its dependencies)."""
    tmp = tmp_path_factory.mktemp("install")
    assert not tmp.resolve().is_relative_to(ROOT), "the temporary folder is inside the repo"
    env = _clean_env(tmp)
    dist, venv, cwd = tmp / "dist", tmp / "venv", tmp / "work"
    cwd.mkdir()
    isolation = [] if importlib.util.find_spec("hatchling") is None else ["--no-build-isolation"]
    build = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", *isolation, "-w", str(dist)]
    _checked(_run([*build, str(ROOT)], tmp, env, 300), "building the wheel")
    [wheel] = dist.glob("mgsim_microgrid-*.whl")  # the distribution name, normalised
    _checked(_run([sys.executable, "-m", "venv", str(venv)], tmp, env, 120), "creating the venv")
    pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "-q", str(wheel)]
    _checked(_run(pip, tmp, env, 600), "installing the wheel")
    return Installed(venv, cwd, env)


def test_the_package_is_imported_from_the_venv(installed: Installed) -> None:
    code = "import mgsim, mgsim.bundled as b; print(mgsim.__file__); print(b.bundled_root())"
    package, bundle = (Path(p) for p in installed.python(code).splitlines())
    venv = installed.venv.resolve()
    assert package.is_relative_to(venv) and not package.is_relative_to(ROOT), package
    assert bundle == package.parent / "_bundled"


def test_scenarios_lists_the_shipped_files_inside_the_venv(installed: Installed) -> None:
    proc = installed.mgsim("scenarios")
    _checked(proc, "mgsim scenarios")
    assert "three_dg.yaml" in proc.stdout and "six_dg_inverter.yaml" in proc.stdout
    paths = installed.mgsim("scenarios", "--paths").stdout.split()
    assert sorted(Path(p).name for p in paths) == sorted(p.name for p in ROOT.glob("scenarios/*"))
    assert all(Path(p).resolve().is_relative_to(installed.venv.resolve()) for p in paths)


def test_version(installed: Installed) -> None:
    proc = installed.mgsim("--version")
    _checked(proc, "mgsim --version")
    assert proc.stdout.strip() == f"mgsim {__version__}"


def test_run_a_shipped_scenario_by_name(installed: Installed) -> None:
    proc = installed.mgsim("run", "three_dg", "-o", "out", "--no-plots")
    _checked(proc, "mgsim run three_dg")
    assert (installed.cwd / "out" / "three_dg.h5").is_file()


def test_a_shipped_sweep_finds_its_scenario(installed: Installed) -> None:
    sweeps = installed.python("import mgsim.bundled as b; print(b.configs_dir() / 'sweeps')")
    proc = installed.mgsim("validate", str(Path(sweeps) / "table3_aij.yaml"))
    _checked(proc, "mgsim validate table3_aij.yaml")
    assert "11 points" in proc.stdout


def test_an_unknown_name_exits_2_without_traceback(installed: Installed) -> None:
    proc = installed.mgsim("run", "nope")
    assert proc.returncode == 2
    assert proc.stderr.strip() == "nope:1:1: no such file"


def test_repro(installed: Installed) -> None:
    proc = installed.mgsim("repro", "-o", "rep", timeout=600)
    _checked(proc, "mgsim repro")
    assert (installed.cwd / "rep" / "reproduction.md").is_file()

"""The non-editable wheel: it carries the package data and runs from an installed copy.

`make test` uses an editable install, in which package data is found in the source tree
whether or not it is declared. These tests build a real wheel, so a resource missing from
`[tool.setuptools.package-data]` fails here and not on a user's machine.
"""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

PACKAGED_SDF = "cobra_drake/models/sdf/cobra.sdf"
REQUIRED_MEMBERS = ("cobra_drake/package.xml", PACKAGED_SDF, "cobra_drake/cli/main.py")

# A setuptools build in the tree writes build/ and *.egg-info/ next to the sources, and a
# stale build/lib would put deleted modules into the wheel. The wheel is therefore built from
# a snapshot of the repository (the files a user's checkout holds) in a temporary directory.
SNAPSHOT_IGNORE = shutil.ignore_patterns(
    ".git",
    ".venv",
    "out",
    "build",
    "dist",
    "*.egg-info",
    "__pycache__",
    ".pytest_cache",
)


def run(cmd, **kwargs) -> subprocess.CompletedProcess:
    result = subprocess.run(
        [str(c) for c in cmd], capture_output=True, text=True, timeout=300, **kwargs
    )
    assert result.returncode == 0, (
        f"{' '.join(map(str, cmd))} exited {result.returncode}\n"
        f"--- stdout ---\n{result.stdout}\n--- stderr ---\n{result.stderr}"
    )
    return result


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel of the repository, built once for this module."""
    tmp = tmp_path_factory.mktemp("wheel")
    source = tmp / "src"
    shutil.copytree(REPO, source, ignore=SNAPSHOT_IGNORE)
    dist = tmp / "dist"
    run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-w",
            dist,
            source,
        ]
    )
    wheels = sorted(dist.glob("cobra_drake-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


@pytest.fixture(scope="module")
def site(wheel, tmp_path_factory) -> Path:
    """A directory holding the wheel installed with `pip install --target`."""
    target = tmp_path_factory.mktemp("installed") / "site"
    run([sys.executable, "-m", "pip", "install", "--no-deps", "--target", target, wheel])
    return target


def test_wheel_carries_package_data_and_the_cli(wheel):
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        missing = [m for m in REQUIRED_MEMBERS if m not in names]
        assert not missing, f"{wheel.name} lacks {missing}"
        packaged = zf.read(PACKAGED_SDF).decode()
    assert packaged == (REPO / PACKAGED_SDF).read_text(), (
        f"{PACKAGED_SDF} in the wheel differs from the repository's"
    )


def test_installed_wheel_imports_and_simulates_outside_the_tree(site, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(site), "MPLBACKEND": "Agg"}

    where = run(
        [sys.executable, "-c", "import cobra_drake, sys; print(cobra_drake.__file__)"],
        cwd=tmp_path,
        env=env,
    ).stdout.strip()
    assert Path(where).resolve().is_relative_to(site.resolve()), (
        f"imported {where}, not the installed copy under {site}"
    )

    out = tmp_path / "out"
    run(
        [
            sys.executable,
            "-m",
            "cobra_drake.cli",
            "simulate",
            REPO / "scenarios" / "paper_tumble.yaml",
            "--out",
            out,
            "--set",
            "duration=0.05",
            "--no-recording",
        ],
        cwd=tmp_path,
        env=env,
    )
    assert (out / "summary.json").is_file()

"""Fixtures of the Python tests: the CLI binary (the second implementation
the bindings are compared with) and the repository root."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root():
    return ROOT


@pytest.fixture(scope="session")
def cli():
    """Runs `slipbench ARGS...`; returns the CompletedProcess (text)."""
    binary = os.environ.get("SLIPBENCH") or str(ROOT / "build" / "slipbench")
    if not os.path.exists(binary):
        pytest.fail(f"the slipbench binary is not built: {binary}")

    def run(*args, check=True, cwd=None):
        p = subprocess.run([binary, *map(str, args)], capture_output=True, text=True, cwd=cwd)
        if check and p.returncode not in (0, 1):
            raise AssertionError(f"slipbench {' '.join(map(str, args))}: exit {p.returncode}\n"
                                 f"{p.stderr}")
        return p

    return run

"""The symbolic derivation fixture of the dynamics crate is up to date."""

import pathlib
import subprocess
import sys

import pytest

SCRIPT = pathlib.Path(__file__).resolve().parents[2] / "scripts" / "derive_models.py"


def test_derivation_fixture_is_not_stale():
    pytest.importorskip("sympy")
    if not SCRIPT.exists():
        pytest.skip("scripts/derive_models.py is not in this tree")
    done = subprocess.run([sys.executable, str(SCRIPT), "--check"], capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr

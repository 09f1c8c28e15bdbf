"""The code follows ament's style rules as configured for ruff (ruff.toml)."""

from pathlib import Path
import shutil
import subprocess
import sys

from conftest import ROOT


def test_ruff_finds_nothing():
    ruff = shutil.which('ruff') or str(Path(sys.executable).parent / 'ruff')
    r = subprocess.run([ruff, 'check', '--output-format', 'concise', '.'], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr

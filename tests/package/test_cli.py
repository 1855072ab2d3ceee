import subprocess
import sys


def test_help_lists_subcommands():
    out = subprocess.run(
        [sys.executable, "-m", "eso_offboard.cli", "--help"], capture_output=True, text=True, check=True
    ).stdout
    for name in ("run", "mock", "demo", "replay", "paper"):
        assert name in out

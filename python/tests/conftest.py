"""Shared fixtures of the epc Python tests (run by `make test` through CTest).

numpy and the module are imported unconditionally: a missing dependency fails the run.
"""
import json
import os
import subprocess
import tempfile

import numpy  # noqa: F401  (a missing numpy is an error, never a skip)
import pytest

import epc


def cli_path():
    """The epc command-line tool of the same build (CTest sets EPC_CLI)."""
    path = os.environ.get("EPC_CLI")
    if not path or not os.path.exists(path):
        raise RuntimeError(f"EPC_CLI={path!r}: set it to build/release/bin/epc (CTest does)")
    return path


def run_cli(*args):
    """Runs the epc tool; its stdout. Fails the test with its stderr on a non-zero exit."""
    p = subprocess.run([cli_path(), *args], capture_output=True, text=True)
    if p.returncode != 0:
        raise AssertionError(f"epc {' '.join(args)} failed ({p.returncode}):\n{p.stderr}")
    return p.stdout


@pytest.fixture
def tmp(tmp_path):
    return tmp_path


def load_json(path):
    with open(path) as f:
        return json.load(f)


__all__ = ["cli_path", "run_cli", "load_json", "epc", "tempfile"]

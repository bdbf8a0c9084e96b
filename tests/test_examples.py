"""The documented examples run and give the answers they promise."""

import math
import runpy

import pytest
from conftest import ROOT


def _run(name):
    return runpy.run_path(str(ROOT / "examples" / name))


def test_brachistochrone_example():
    times = _run("brachistochrone.py")["main"]()
    assert times == pytest.approx({"lg": 1.8016031, "lgr": 1.8016031}, rel=1e-5)


def test_multiphase_example():
    assert _run("multiphase_rendezvous.py")["main"]() == pytest.approx(2 * math.sqrt(3), rel=1e-6)

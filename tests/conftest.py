"""Shared test data: the paper's example plants and published controllers."""

from __future__ import annotations

from pathlib import Path

import pytest

import folmi
from folmi import Controller, IntervalPlant

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

# a small, cheap plant and controller as file texts (hardening and fuzz tests)
SMALL_PLANT = """\
name = "small"
alpha = 0.8
C = [[1.0, 0.0]]

[A]
lower = [[-2.0, 0.9], [-1.1, -3.0]]
upper = [[-1.8, 1.0], [-1.0, -3.0]]

[B]
lower = [[0.0], [1.0]]
upper = [[0.0], [1.2]]
"""
SMALL_CONTROLLER = "order = 1\nA_C = [[-2.0]]\nB_C = [[0.5]]\nC_C = [[0.3]]\nD_C = [[-0.5]]\n"


def paper_plant(k: int) -> IntervalPlant:
    """Example k (1: eq. 41, α = 0.75; 2: eq. 42, α = 1.2) of the paper."""
    return folmi.load_plant(EXAMPLES / f"paper-example-{k}.toml")


def paper_controller(table: int, nc: int, plant: IntervalPlant | None = None) -> Controller:
    """The published controller of order nc from Table 1 or 2."""
    return folmi.load_controller(EXAMPLES / f"paper-table-{table}-nc{nc}.toml",
                                 plant or paper_plant(table))


@pytest.fixture(scope="session")
def example1() -> IntervalPlant:
    return paper_plant(1)


@pytest.fixture(scope="session")
def example2() -> IntervalPlant:
    return paper_plant(2)


@pytest.fixture(autouse=True)
def _close_pyplot_figures():
    """The plot functions make pyplot figures (as python-control's do): close them."""
    yield
    import sys

    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close("all")

"""folmi: robust controllers for fractional-order interval systems, designed and certified."""

from .io import InputError, load_controller, load_plant
from .models import Controller, IntervalMatrix, IntervalPlant, closed_loop, closed_loop_batch
from .plotting import plot_eigenvalues, plot_response
from .simulation import SimulationResult, simulate, simulate_closed_loop
from .stability import Verification, matignon_margin, verify
from .synthesis import DesignResult, design
from .uncertainty import decompose

__version__ = "0.1.0"

__all__ = [
    "Controller",
    "DesignResult",
    "InputError",
    "SimulationResult",
    "IntervalMatrix",
    "IntervalPlant",
    "Verification",
    "closed_loop",
    "closed_loop_batch",
    "decompose",
    "design",
    "load_controller",
    "load_plant",
    "matignon_margin",
    "plot_eigenvalues",
    "plot_response",
    "simulate",
    "simulate_closed_loop",
    "verify",
    "__version__",
]

"""folmi: robust controllers for fractional-order interval systems, designed and certified."""

from importlib import import_module
from types import ModuleType

from .errors import InputError, SolverFailure

__version__ = "0.1.0"

# heavy parts (CVXPY, matplotlib, python-control, dask) load on first use
_LAZY = {
    "load_controller": "io",
    "load_plant": "io",
    "Controller": "models",
    "IntervalMatrix": "models",
    "IntervalPlant": "models",
    "closed_loop": "models",
    "closed_loop_batch": "models",
    "plot_eigenvalues": "plotting",
    "plot_response": "plotting",
    "SimulationResult": "simulation",
    "simulate": "simulation",
    "simulate_closed_loop": "simulation",
    "Verdict": "stability",
    "Verification": "stability",
    "matignon_margin": "stability",
    "verify": "stability",
    "DesignOptions": "synthesis",
    "DesignResult": "synthesis",
    "design": "synthesis",
    "decompose": "uncertainty",
    "robust_margin": "margin",
    "RobustMargin": "margin",
    "frequency_response": "frequency",
    "nyquist_count": "frequency",
    "stability_margins": "frequency",
    "plot_bode": "plotting",
    "Realization": "realization",
    "load_realization": "realization",
    "realize": "realization",
    "json_schema": "schema",
    "LFT": "lft",
}


_CALLABLE_MODULES = ("sweep", "lft")


class _CallableModule(ModuleType):
    """A submodule that runs its namesake function when called: ``folmi.sweep(...)`` is
    ``folmi.sweep.sweep(...)``, ``folmi.lft(...)`` is ``folmi.lft.lft(...)``."""

    def __call__(self, *args, **kwargs):
        return getattr(self, self.__name__.rsplit(".", 1)[-1])(*args, **kwargs)


def __getattr__(name: str):
    # folmi.sweep, folmi.lft: the modules folmi/sweep.py and folmi/lft.py, imported on first
    # use (sweep imports dask only when a sweep runs); each module is callable:
    # folmi.sweep(plants, ...) runs folmi.sweep.sweep, folmi.lft(plant, controller) folmi.lft.lft
    if name in _CALLABLE_MODULES:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    if name in _LAZY:
        value = getattr(import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | set(_CALLABLE_MODULES))


__all__ = [
    "Controller",
    "DesignOptions",
    "DesignResult",
    "InputError",
    "SolverFailure",
    "Verdict",
    "SimulationResult",
    "IntervalMatrix",
    "IntervalPlant",
    "Verification",
    "closed_loop",
    "closed_loop_batch",
    "json_schema",
    "robust_margin",
    "decompose",
    "design",
    "load_controller",
    "load_plant",
    "matignon_margin",
    "plot_eigenvalues",
    "plot_response",
    "simulate",
    "simulate_closed_loop",
    "sweep",
    "verify",
    "frequency_response",
    "nyquist_count",
    "stability_margins",
    "plot_bode",
    "Realization",
    "load_realization",
    "realize",
    "LFT",
    "lft",
    "__version__",
]

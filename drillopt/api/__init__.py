"""The public API: the command line's verbs as functions, with quantities in units.

``import drillopt as do`` gives these functions at the top level::

    case = do.load_case("ritto2009")
    summary = do.modes(case)                       # modes, weights, hook load, f_c,cr
    res = do.simulate(case, wob="100 kN", rpm=120)  # a Result (time series, metrics)
    mc = do.montecarlo(case, samples=64, sigma="5 kN", seed=1)
    grid = do.map(case, wob="60 kN:100 kN:5", rpm="60:180:7")  # a MapResult (per-cell metrics)
    diagram = do.campbell(case, rpm="0:250:51", orders="1,3")  # a CampbellDiagram
    study = do.load_study("studies/robust_vs_nominal.toml")
    sol = do.optimize(study)                       # robust; nominal=True for W_0 = w_0
    table = do.compare(study)

Values with units are accepted where a quantity is asked for: a string (``"100 kN"``,
``"22.5 klbf"``, ``"500 gpm"``, ``"2 rev/s"``), a pint quantity, or a plain number in SI (N,
m^3/s, s; for ``rpm`` a plain number is revolutions per minute, as a driller reads it).
Everything is converted to SI once, here; the stages below work in SI only.

The verbs live in :mod:`drillopt.api.cases` (:func:`load_case`, :func:`modes`),
:mod:`drillopt.api.runs` (:func:`simulate`, :func:`montecarlo`, :func:`map`),
:mod:`drillopt.api.lateral` (:func:`campbell`) and :mod:`drillopt.api.studies`
(:func:`load_study`, :func:`optimize`, :func:`compare`); this package gives them all.
"""

from drillopt.api.cases import load_case, modes
from drillopt.api.lateral import campbell
from drillopt.api.runs import map, montecarlo, simulate
from drillopt.api.studies import compare, load_study, optimize
from drillopt.io.inputs import QuantityLike, as_si

__all__ = [
    "QuantityLike",
    "as_si",
    "campbell",
    "compare",
    "load_case",
    "load_study",
    "map",
    "modes",
    "montecarlo",
    "optimize",
    "simulate",
]

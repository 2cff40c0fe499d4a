"""How a limit kind is written in a study file: its ``[limits.NAME]`` table and defaults
(:class:`LimitFile`, part of each registered kind of :mod:`drillopt.optim.limits`; the study
file's schema, :mod:`drillopt.optim.studyschema`, is generated from them)."""

from __future__ import annotations

from dataclasses import dataclass

#: the risk measures a probabilistic limit may take (a deterministic one is constrained as it is)
PROBABILISTIC_FORMS: tuple[str, str, str] = ("expectation", "cvar", "chance")


@dataclass(frozen=True)
class LimitFile:
    """How a limit is written in a study file (its ``[limits.NAME]`` table) and its defaults.

    Attributes
    ----------
    text : str
        The table's description.
    enabled : bool
        Imposed unless the file says otherwise.
    form : str
        The default risk measure ("deterministic" for a deterministic kind).
    max : float
        The default bound, SI.
    forms : tuple of str
        The risk measures a file may choose.
    forms_note : str
        Why only those, if not all.
    max_example : str, optional
        The bound as a quantity with its unit (``"20 MPa"``); None: a plain number.
    max_dimension : str, optional
        Its SI unit, with ``max_example``.
    max_description : str
        What the bound is.
    max_upper : float, optional
        An upper end of the bound (a concentration is below 1), with ``max_note`` saying why.
    max_note : str
        See ``max_upper``.
    smoothing_dimension : str, optional
        The SI unit of the smooth version's temperature (its default is the kind's
        ``smoothing``); None: no smoothing field.
    smoothing_of : str
        What the temperature smooths.
    scf : bool
        The table has a stress-concentration factor ``scf`` (k_t >= 1, default 1).
    """

    text: str
    enabled: bool
    form: str
    max: float
    forms: tuple[str, ...] = PROBABILISTIC_FORMS
    forms_note: str = ""
    max_example: str | None = None
    max_dimension: str | None = None
    max_description: str = "the bound on q"
    max_upper: float | None = None
    max_note: str = ""
    smoothing_dimension: str | None = None
    smoothing_of: str = ""
    scf: bool = False


__all__ = ["PROBABILISTIC_FORMS", "LimitFile"]

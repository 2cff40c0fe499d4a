"""Stresses along the string from the FE displacements (issue: the lateral side; docs/lateral.md).

At each end of every element (a "stress point": two per interior node, one at the top and the
bit) the element's shape functions (:func:`drillopt.fe.shape.shape_rows`, the interdependent
Timoshenko interpolation of docs/model.md section 3) give the strains of the section from its 12
nodal DOFs: the axial strain u', the twist rate theta_x' and the bending curvatures theta_y',
theta_z'. With the section's constants (Timoshenko beam theory, e.g. Gere and Timoshenko,
Mechanics of Materials, ch. 5 and 3):

- axial force N = N_0(x) + E A u' (N_0 the prestress's effective axial force, tension > 0);
- torque T = G I_p theta_x';
- bending moments M_y = E I theta_y', M_z = E I theta_z', resultant M = sqrt(M_y^2 + M_z^2);

and at the outer fibre r_o, times the stress-concentration factor k_t of a connection:

- axial stress sigma_a = k_t N / A; bending stress sigma_b = k_t M r_o / I (the largest over the
  circumference, where the bending adds to the axial stress);
- torsional shear tau = k_t T r_o / I_p;
- von Mises sigma_vm = sqrt((|sigma_a| + sigma_b)^2 + 3 tau^2), the largest over the
  circumference of sqrt(sigma^2 + 3 tau^2) with sigma = sigma_a + sigma_b cos(phi) (the torsional
  shear is the same all around the tube).

The strains are linear in the displacements: :func:`stress_points` builds the (n_points, 4,
n_dofs) rows once, so that a state (or a reduced basis phi, rows @ phi) gives them by one product.
For the static solution of a tip-loaded cantilever (cubic deflection, quadratic rotation) and for
pure torsion the interpolation is exact, and so are these stresses (tests/test_lateral_stress.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drillopt.fe.elements import shear_parameter
from drillopt.fe.mesh import DOF, Mesh
from drillopt.fe.shape import shape_rows

#: the strains of a stress point, in the order of the rows' second axis
STRAINS = ("axial", "twist", "curvature_y", "curvature_z")


@dataclass(frozen=True)
class StressPoints:
    """The stress points of a mesh (plain data).

    Attributes
    ----------
    x : numpy.ndarray
        (P,) positions from the top (m).
    node : numpy.ndarray
        (P,) the node each point sits at.
    element : numpy.ndarray
        (P,) the element each point belongs to.
    rows : numpy.ndarray
        (P, 4, n_dofs) strain rows in the order of :data:`STRAINS`.
    area, inertia, polar_inertia, outer_radius : numpy.ndarray
        (P,) the section's A (m^2), I (m^4), I_p (m^4) and r_o (m).
    young, shear : numpy.ndarray
        (P,) E and G (Pa).
    """

    x: np.ndarray
    node: np.ndarray
    element: np.ndarray
    rows: np.ndarray
    area: np.ndarray
    inertia: np.ndarray
    polar_inertia: np.ndarray
    outer_radius: np.ndarray
    young: np.ndarray
    shear: np.ndarray

    @property
    def size(self) -> int:
        return int(self.x.size)


def stress_points(mesh: Mesh, shear: bool = True) -> StressPoints:
    """The two end points of every element with their strain rows (module docstring).

    Parameters
    ----------
    mesh : drillopt.fe.mesh.Mesh
        The string's mesh.
    shear : bool
        Timoshenko (True, the model's elements) or Euler-Bernoulli interpolation.
    """
    n_e = mesh.n_elements
    rows = np.zeros((2 * n_e, len(STRAINS), mesh.n_dofs))
    comps = (DOF.U, DOF.TX, DOF.TY, DOF.TZ)
    cols = {}
    for e in range(n_e):
        sec = mesh.sections[mesh.element_section[e]]
        le = float(mesh.element_length[e])
        phi = shear_parameter(sec, le, shear)
        dofs = mesh.element_dofs(e)
        for end, xi in enumerate((0.0, 1.0)):
            _, dN = shape_rows(xi, le, phi)
            for k, comp in enumerate(comps):
                rows[2 * e + end, k, dofs] = dN[comp]
        cols[e] = sec
    secs = [cols[e] for e in range(n_e) for _ in (0, 1)]
    return StressPoints(
        x=np.repeat(mesh.x, 2)[1:-1],
        node=np.repeat(np.arange(mesh.n_nodes), 2)[1:-1],
        element=np.repeat(np.arange(n_e), 2),
        rows=rows,
        area=np.array([s.area for s in secs]),
        inertia=np.array([s.inertia for s in secs]),
        polar_inertia=np.array([s.polar_inertia for s in secs]),
        outer_radius=np.array([s.outer_diameter / 2 for s in secs]),
        young=np.array([s.material.youngs_modulus for s in secs]),
        shear=np.array([s.material.shear_modulus for s in secs]),
    )


def section_stresses(
    axial_force: np.ndarray,
    torque: np.ndarray,
    moment: np.ndarray,
    area: np.ndarray,
    inertia: np.ndarray,
    polar_inertia: np.ndarray,
    outer_radius: np.ndarray,
    scf: float | np.ndarray = 1.0,
) -> dict[str, np.ndarray]:
    """The outer-fibre stresses of tube sections (module docstring), in Pa.

    Parameters
    ----------
    axial_force, torque, moment : numpy.ndarray
        N (N, tension > 0), T (N m) and the resultant bending moment M >= 0 (N m); broadcast
        with the section constants.
    area, inertia, polar_inertia, outer_radius : numpy.ndarray
        A, I, I_p, r_o of the sections.
    scf : float or numpy.ndarray
        Stress-concentration factor k_t >= 1 (1: the plain tube).

    Returns
    -------
    dict
        ``axial``, ``bending``, ``shear`` and ``von_mises`` (Pa).
    """
    sa = scf * np.asarray(axial_force) / area
    sb = scf * np.abs(moment) * outer_radius / inertia
    tau = scf * np.asarray(torque) * outer_radius / polar_inertia
    vm = np.sqrt((np.abs(sa) + sb) ** 2 + 3.0 * tau**2)
    return {"axial": sa, "bending": sb, "shear": tau, "von_mises": vm}


def point_stresses(
    points: StressPoints,
    q: np.ndarray,
    prestress: np.ndarray | None = None,
    scf: float | np.ndarray = 1.0,
) -> dict[str, np.ndarray]:
    """The stresses at every stress point for displacements q.

    Parameters
    ----------
    points : StressPoints
        From :func:`stress_points`.
    q : numpy.ndarray
        (n_dofs,) or (n_dofs, T) full FE displacements (deviations from the prestressed state).
    prestress : numpy.ndarray, optional
        (P,) the prestress's effective axial force N_0 at the points (N, tension > 0); 0 if None.
    scf : float or numpy.ndarray
        Stress-concentration factor (scalar or (P,)).

    Returns
    -------
    dict
        ``axial_force``, ``torque``, ``moment`` and the stresses of :func:`section_stresses`,
        each (P,) or (P, T).
    """
    q = np.asarray(q, float)
    strains = np.einsum("pkd,d...->pk...", points.rows, q)
    col = (slice(None),) + (None,) * (q.ndim - 1)
    n0 = 0.0 if prestress is None else np.asarray(prestress, float)[col]
    axial = n0 + (points.young * points.area)[col] * strains[:, 0]
    torque = (points.shear * points.polar_inertia)[col] * strains[:, 1]
    ei = (points.young * points.inertia)[col]
    moment = ei * np.hypot(strains[:, 2], strains[:, 3])
    out = section_stresses(
        axial,
        torque,
        moment,
        points.area[col],
        points.inertia[col],
        points.polar_inertia[col],
        points.outer_radius[col],
        scf if np.ndim(scf) == 0 else np.asarray(scf)[col],
    )
    return {"axial_force": axial, "torque": torque, "moment": moment, **out}


def reduced_rows(points: StressPoints, phi: np.ndarray) -> np.ndarray:
    """(P, 4, n) strain rows on a basis phi (n_dofs, n): the strains of modal coordinates."""
    return np.einsum("pkd,dn->pkn", points.rows, phi)


#: the figures of :meth:`StringStresses.summary`, in its order (``simulate --stresses`` and the
#: columns of ``map --stresses``)
SUMMARY_KEYS = (
    "max_von_mises_pa",
    "max_von_mises_x_m",
    "fatigue_damage_per_hour",
    "fatigue_hot_spot_x_m",
)

#: material angles around the circumference at which the fibre stress is followed for fatigue
FATIGUE_ANGLES = 8


@dataclass(frozen=True)
class StringStresses:
    """Stresses and fatigue along the string over a window of a run (plain data, SI).

    Attributes
    ----------
    x : numpy.ndarray
        (P,) stress-point positions (m).
    node : numpy.ndarray
        (P,) their nodes.
    max_von_mises, max_bending : numpy.ndarray
        (P,) the largest von Mises and bending stresses over the window (Pa).
    damage_per_hour : numpy.ndarray
        (P,) Miner's damage rate of the fibre stress (the worst of :data:`FATIGUE_ANGLES`
        material angles; 1 / h).
    scf : float
        The stress-concentration factor applied.
    window : tuple of float
        The window (s).
    curve : str
        The S-N curve's name.
    series : dict
        node -> {"time", "von_mises", "bending", "fibre"} over the window at the nodes asked
        (the point below the node where two meet).
    """

    x: np.ndarray
    node: np.ndarray
    max_von_mises: np.ndarray
    max_bending: np.ndarray
    damage_per_hour: np.ndarray
    scf: float
    window: tuple[float, float]
    curve: str
    series: dict

    def to_dataset(self):
        """The stresses as an xarray Dataset (SI, the unit in each name), to merge into a run's
        Result: per stress point (dimension ``stress_point``: ``stress_point_x_m``,
        ``stress_point_node``) the window's ``max_von_mises_pa``, ``max_bending_pa`` and
        ``fatigue_damage_per_hour``, and for each node kept (:func:`run_stresses` ``nodes``)
        ``von_mises_pa_node<k>``, ``bending_pa_node<k>`` and ``fibre_stress_pa_node<k>`` (the
        fibre at material angle 0) over ``stress_time_s``; the factor, window and curve in the
        attributes."""
        import xarray as xr

        point = ("stress_point", np.arange(self.x.size))
        data = {
            "stress_point_x_m": ("stress_point", self.x),
            "stress_point_node": ("stress_point", self.node.astype(np.int32)),
            "max_von_mises_pa": ("stress_point", self.max_von_mises),
            "max_bending_pa": ("stress_point", self.max_bending),
            "fatigue_damage_per_hour": ("stress_point", self.damage_per_hour),
        }
        coords = {"stress_point": point[1]}
        for node, ser in self.series.items():
            coords["stress_time_s"] = ser["time"]
            data[f"von_mises_pa_node{node}"] = ("stress_time_s", ser["von_mises"])
            data[f"bending_pa_node{node}"] = ("stress_time_s", ser["bending"])
            data[f"fibre_stress_pa_node{node}"] = ("stress_time_s", ser["fibre"])
        attrs = {
            "stress_scf": self.scf,
            "stress_window_s": list(self.window),
            "stress_sn_curve": self.curve,
        }
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def summary(self) -> dict:
        """The figures ``simulate --json`` reports (:data:`SUMMARY_KEYS`): ``max_von_mises_pa``,
        ``max_von_mises_x_m``, ``fatigue_damage_per_hour``, ``fatigue_hot_spot_x_m``."""
        i = int(np.argmax(self.max_von_mises))
        j = int(np.argmax(self.damage_per_hour))
        return {
            "max_von_mises_pa": float(self.max_von_mises[i]),
            "max_von_mises_x_m": float(self.x[i]),
            "fatigue_damage_per_hour": float(self.damage_per_hour[j]),
            "fatigue_hot_spot_x_m": float(self.x[j]),
        }


def case_curve(case):
    """The S-N curve of a case's ``[fatigue]`` table (:class:`drillopt.io.case.Fatigue`)."""
    from drillopt.lateral.fatigue import SNCurve

    f = case.fatigue
    return SNCurve(
        log_a1=f.log_a1, m1=f.m1, log_a2=f.log_a2, m2=f.m2, n_knee=f.knee_cycles, name=f.curve
    )


def run_stresses(
    result,
    model,
    window: tuple[float, float] | None = None,
    nodes: tuple[int, ...] = (),
    scf: float | None = None,
    curve=None,
) -> StringStresses:
    """The stresses along the string over a window of a run kept with its states.

    Parameters
    ----------
    result : drillopt.dynamics.results.Result
        A run with its modal coordinates (``simulate(..., keep_states=True)``: the series
        ``q``).
    model : drillopt.reduced.model.Model
        The model the run was made on (its basis phi, FE model and prestress).
    window : tuple of float, optional
        [t_a, t_b] (s); the whole run by default.
    nodes : tuple of int
        Nodes whose series are kept.
    scf : float, optional
        Stress-concentration factor k_t >= 1 on every stress (default: the case's
        ``[fatigue] scf``, 1 unless given).
    curve : drillopt.lateral.fatigue.SNCurve, optional
        The S-N curve (default: the case's ``[fatigue]`` curve, DNV-RP-C203 B1 in air unless
        given; :func:`case_curve`).

    Returns
    -------
    StringStresses

    Notes
    -----
    The axial force is the prestress's true axial force N_true at the run's bit force and flow
    (:func:`drillopt.reduced.prestress.true_axial_force`: the wall force, tension > 0) plus
    E A u'. For fatigue the string rotates under its bending moment: the fibre at material
    angle alpha (the section turned by theta_x, the node's rotation) carries
    sigma = N / A + (r_o / I) (M_y sin(theta_x + alpha) - M_z cos(theta_x + alpha)) (the
    bending strain of u_x = u - Y theta_z + Z theta_y, docs/model.md section 2), so rotating
    bending gives one cycle of range 2 sigma_b per revolution; its rainflow damage is taken at
    :data:`FATIGUE_ANGLES` angles and the worst kept.
    """
    if "q" not in result.dataset:
        raise ValueError(
            "result: got a run without its states, expected one simulated with "
            "keep_states=True (the series 'q')"
        )
    return modal_stresses(
        np.asarray(result["q"]),
        result.time,
        model,
        result.attrs["bit_force_n"],
        result.attrs["inlet_velocity_m_per_s"],
        window,
        nodes,
        scf,
        curve,
    )


def modal_stresses(
    q: np.ndarray,
    time: np.ndarray,
    model,
    bit_force: float,
    inlet_velocity: float,
    window: tuple[float, float] | None = None,
    nodes: tuple[int, ...] = (),
    scf: float | None = None,
    curve=None,
    fatigue: bool = True,
) -> StringStresses:
    """The stresses along the string from a run's modal coordinates (what :func:`run_stresses`
    computes, without a Result: the operating map's workers call it on the engine's states).

    Parameters
    ----------
    q : numpy.ndarray
        (T, n) the modal coordinates q at the samples ``time`` (the first n columns of the
        engine's state, :class:`drillopt.dynamics.engine.EngineRun`).
    time : numpy.ndarray
        (T,) their times (s), increasing.
    model : drillopt.reduced.model.Model
        The model the run was made on (its basis phi, FE model and prestress).
    bit_force, inlet_velocity : float
        The run's f_c (N) and U_i (m/s): the prestress's true axial force at them.
    window, nodes, scf, curve
        As in :func:`run_stresses`.
    fatigue : bool
        Count the cycles and the damage (the rainflow counting is nearly all of the cost);
        False leaves ``damage_per_hour`` NaN (the stresses only).

    Returns
    -------
    StringStresses
        The same numbers, bit for bit, as :func:`run_stresses` of the Result of this run.
    """
    from drillopt.lateral.fatigue import damage_rate_per_hour
    from drillopt.reduced.prestress import true_axial_force

    scf = model.case.fatigue.scf if scf is None else scf
    if not (np.isfinite(scf) and scf >= 1.0):
        raise ValueError(f"scf: got {scf!r}, expected a stress-concentration factor >= 1")
    curve = case_curve(model.case) if curve is None else curve
    t = np.asarray(time, float)
    t_a, t_b = (float(t[0]), float(t[-1])) if window is None else map(float, window)
    sel = (t >= t_a - 1e-12) & (t <= t_b + 1e-12)
    if sel.sum() < 2:
        raise ValueError(
            f"window: got [{t_a}, {t_b}] s, expected at least two samples of the run "
            f"[{t[0]}, {t[-1]}] s"
        )
    q = np.asarray(q, float)[sel].T  # (n, T)
    fe = model.fe
    pts = stress_points(fe.mesh, shear=model.reduced.shear)
    strains = np.einsum("pkn,nt->pkt", reduced_rows(pts, model.reduced.phi), q)
    fluid = fe.fluid(inlet_velocity)
    n_true = true_axial_force(fe, bit_force, fluid).ravel()  # (2 e + end)
    ea, gj, ei = pts.young * pts.area, pts.shear * pts.polar_inertia, pts.young * pts.inertia
    axial = n_true[:, None] + ea[:, None] * strains[:, 0]
    torque = gj[:, None] * strains[:, 1]
    m_y, m_z = ei[:, None] * strains[:, 2], ei[:, None] * strains[:, 3]
    col = (slice(None), None)
    st = section_stresses(
        axial,
        torque,
        np.hypot(m_y, m_z),
        pts.area[col],
        pts.inertia[col],
        pts.polar_inertia[col],
        pts.outer_radius[col],
        scf,
    )
    # the nodes' rotation theta_x (the rigid spin included) at the points
    tx = model.reduced.phi[fe.mesh.dofs(DOF.TX)][pts.node] @ q  # (P, T)
    k = pts.outer_radius[col] / pts.inertia[col]
    duration = t_b - t_a
    damage = np.zeros(pts.size)
    fibres = {}
    for alpha in 2 * np.pi * np.arange(FATIGUE_ANGLES) / FATIGUE_ANGLES:
        fibre = scf * (
            axial / pts.area[col] + k * (m_y * np.sin(tx + alpha) - m_z * np.cos(tx + alpha))
        )
        fibres[alpha] = fibre
        if not fatigue:
            continue
        rates = np.array([damage_rate_per_hour(f, duration, curve) for f in fibre])
        damage = np.maximum(damage, rates)
    if not fatigue:
        damage = np.full(pts.size, np.nan)
    series = {}
    for node in nodes:
        hit = np.flatnonzero(pts.node == int(node))
        if hit.size == 0:
            raise ValueError(
                f"nodes: got {node!r}, expected a node index in [0, {fe.mesh.n_nodes})"
            )
        i = int(hit[-1])  # the element below the node (its top end), or the bit's last point
        series[int(node)] = {
            "time": t[sel],
            "von_mises": st["von_mises"][i],
            "bending": st["bending"][i],
            "fibre": fibres[0.0][i],
        }
    return StringStresses(
        x=pts.x,
        node=pts.node,
        max_von_mises=st["von_mises"].max(axis=1),
        max_bending=st["bending"].max(axis=1),
        damage_per_hour=damage,
        scf=float(scf),
        window=(t_a, t_b),
        curve=curve.name,
        series=series,
    )


__all__ = [
    "FATIGUE_ANGLES",
    "STRAINS",
    "SUMMARY_KEYS",
    "StressPoints",
    "StringStresses",
    "case_curve",
    "modal_stresses",
    "point_stresses",
    "reduced_rows",
    "run_stresses",
    "section_stresses",
    "stress_points",
]

"""The Zarr store of a Monte Carlo study: its layout, creation, resume check and batch writes.

Store layout (Zarr v3 group, readable with ``xarray.open_zarr``): attrs ``drillopt_study`` (the
study's plain-data spec) and ``study_key`` (its hash); arrays ``time`` (T), ``hook_load``,
``hook_load_deviation``, ``status``, ``failure_time`` (N), ``input_<parameter>`` (N) for each
other uncertain input, one (N, T) array per series of
:data:`drillopt.uq.scenarios.SERIES` plus ``iterations``, one (N,) array per metric of
:data:`drillopt.uq.scenarios.METRICS` (prefixed ``metric_``), and ``batch_wall_time`` (batches).

Only the process that runs the study writes the store; each batch is written when it arrives
and marked done last (its ``status`` entries), so a study killed at any moment leaves a store
whose done batches are complete.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from drillopt.uq.inputs import INPUT_UNITS
from drillopt.uq.scenarios import METRICS, SERIES, STATUS, ScenarioBatch
from drillopt.uq.study import STORE_VERSION, MonteCarloStudy

#: time samples per chunk of the (N, T) arrays
TIME_CHUNK = 4096


def open_store(path: str | os.PathLike[str] | None, study: MonteCarloStudy, resume: bool):
    """The store of ``study`` (:func:`open_group`): a new one gets the arrays of the layout and
    the study's spec and key; a resumed one must hold the same study."""

    def same_study(old_spec: dict[str, Any]) -> bool:
        # a store written before fields with defaults were added (to the options, say) holds
        # the same study if its spec, read back with those defaults, is this one
        normal = normalised_spec(old_spec)
        return normal is not None and normal == study.spec()

    def differing(old_spec: dict[str, Any]) -> list[str]:
        normal = normalised_spec(old_spec)
        return differing_fields(old_spec if normal is None else normal, study.spec())

    group, created = open_group(
        path, resume, study.key(), ("study_key", "drillopt_study"), same_study, differing
    )
    if not created:
        return group
    create_arrays(group, study)
    group.attrs.update(
        {
            "drillopt_study": study.spec(),
            "study_key": study.key(),
            # resolved from the options and the case (the spec keeps None = "the case's")
            "nonlinear_forces": study.nonlinear_forces,
            "kinematics": study.kinematics,
        }
    )
    return group


def open_group(
    path: str | os.PathLike[str] | None,
    resume: bool,
    key: str,
    attrs: tuple[str, str],
    same: Callable[[dict[str, Any]], bool] | None = None,
    differing: Callable[[dict[str, Any]], list[str]] | None = None,
) -> tuple[Any, bool]:
    """A study's Zarr group: new (in memory when ``path`` is None, else in an empty or new
    directory), or reopened with ``resume`` after checking that it holds the same study.

    Parameters
    ----------
    path : path-like or None
        The store's directory.
    resume : bool
        Continue the study a store holds (else a store that holds one is refused).
    key : str
        The study's key (a hash of its spec).
    attrs : (str, str)
        The names of the store's key and spec attributes.
    same : callable, optional
        old spec -> True if a store of another key holds this study all the same (written
        before fields with defaults were added).
    differing : callable, optional
        old spec -> the differing fields named in the error (by default
        :func:`differing_fields` against nothing: the spec's fields).

    Returns
    -------
    group, created : zarr.Group, bool
        ``created``: a new group (its arrays and attributes are the caller's to write).

    Raises
    ------
    FileExistsError
        ``path`` holds a study and ``resume`` is False, or is a non-empty directory that is no
        drillopt store.
    ValueError
        On resume, the store holds another study (the differing fields are named).
    """
    import zarr

    key_attr, spec_attr = attrs
    if path is None:
        return zarr.open_group(store=zarr.storage.MemoryStore(), mode="w"), True
    path = Path(path)
    exists = (path / "zarr.json").exists()
    if exists and not resume:
        raise FileExistsError(
            f"store: got {str(path)!r}, which already holds a study; pass resume=True "
            "(--resume) to continue it, or choose another path"
        )
    if exists:
        group = zarr.open_group(store=str(path), mode="r+")
        old_key = group.attrs.get(key_attr)
        if old_key != key:
            old = dict(group.attrs.get(spec_attr, {}))
            if old and same is not None and same(old):
                return group, False
            if old:
                diff = differing(old) if differing is not None else sorted(old)
                what = f"differing fields: {', '.join(diff) or 'case details'}"
            else:
                what = "it is not a drillopt store of this kind"
            raise ValueError(
                f"resume: the store {str(path)!r} holds another study (key {old_key}, "
                f"expected {key}); {what}"
            )
        return group, False
    if path.exists() and any(path.iterdir()):
        raise FileExistsError(
            f"store: got {str(path)!r}, expected a new or empty directory (it is not a "
            "drillopt store)"
        )
    return zarr.open_group(store=str(path), mode="w"), True


def normalised_spec(spec: dict[str, Any]) -> dict[str, Any] | None:
    """``spec`` read back as a study and written again (missing fields get their defaults);
    None if it is not a readable study of this store version."""
    if spec.get("store_version") != STORE_VERSION:
        return None
    try:
        return MonteCarloStudy.from_spec(spec).spec()
    except (KeyError, TypeError, ValueError):
        return None


def differing_fields(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Top-level fields of two specs that differ, with the differing keys of a table
    ("options.nonlinear", "case.model")."""
    out = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k), new.get(k)
        if a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict):
            sub = sorted(s for s in set(a) | set(b) if a.get(s) != b.get(s))
            out.extend(f"{k}.{s}" for s in sub)
        else:
            out.append(k)
    return out


def create_arrays(group, study: MonteCarloStudy) -> None:
    o = study.options
    t = np.arange(0, o.n_steps + 1, study.save_every) * o.dt
    N, B, T = study.samples, study.batch, t.size
    tc = min(T, TIME_CHUNK)

    def arr(name, shape, chunks, dtype, fill, dims, units="", compressors="auto"):
        return group.create_array(
            name,
            shape=shape,
            chunks=chunks,
            dtype=dtype,
            fill_value=fill,
            dimension_names=dims,
            attributes={"units": units},
            compressors=compressors,
        )

    arr("time", (T,), (T,), "f8", np.nan, ("time",), "s")[:] = t
    arr("realisation", (N,), (B,), "i8", -1, ("realisation",))[:] = np.arange(N)
    hook = study.hook_loads()
    arr("hook_load", (N,), (B,), "f8", np.nan, ("realisation",), "N")[:] = hook
    dev = hook - study.mean_hook_load
    arr("hook_load_deviation", (N,), (B,), "f8", np.nan, ("realisation",), "N")[:] = dev
    values = study.input_values()
    for j, u in enumerate(study.inputs):
        unit = INPUT_UNITS[u.parameter].replace("*", " ").replace("dimensionless", "1")
        arr(f"input_{u.parameter}", (N,), (B,), "f8", np.nan, ("realisation",), unit)[:] = values[
            :, j
        ]
    arr("status", (N,), (B,), "i1", STATUS["not run"], ("realisation",))
    arr("failure_time", (N,), (B,), "f8", np.nan, ("realisation",), "s")
    for name, unit in SERIES.items():
        # float series barely compress (to about 64 %) and compressing them costs the writing
        # process CPU time that the workers need: stored raw
        arr(name, (N, T), (B, tc), "f8", np.nan, ("realisation", "time"), unit, None)
    arr("iterations", (N, T), (B, tc), "i2", 0, ("realisation", "time"))
    for name in METRICS:
        arr(f"metric_{name}", (N,), (B,), "f8", np.nan, ("realisation",))
    if study.stresses:
        arr("metric_max_von_mises_pa", (N,), (B,), "f8", np.nan, ("realisation",), "Pa")
    if study.fatigue:
        arr("metric_fatigue_damage_per_hour", (N,), (B,), "f8", np.nan, ("realisation",), "1/h")
        arr("metric_fatigue_hot_spot_x_m", (N,), (B,), "f8", np.nan, ("realisation",), "m")
    nb = study.n_batches
    arr("batch_wall_time", (nb,), (nb,), "f8", np.nan, ("batch",), "s")


def write_batch(
    group, study: MonteCarloStudy, b: int, out: ScenarioBatch, arrays: dict | None = None
) -> None:
    """Write batch ``b`` into the store's ``group``, its status last (that marks it done).

    ``arrays``: a dict the caller keeps between batches, in which the store's arrays are
    remembered (opening one reads its metadata: about a third of a small write's time)."""
    arrays = {} if arrays is None else arrays

    def arr(name: str):
        if name not in arrays:
            arrays[name] = group[name]
        return arrays[name]

    sl = slice(b * study.batch, b * study.batch + out.size)
    for name in SERIES:
        arr(name)[sl, :] = out.series[name]
    arr("iterations")[sl, :] = out.iterations
    for name in METRICS:
        arr(f"metric_{name}")[sl] = out.metrics[name]
    if study.stresses:
        arr("metric_max_von_mises_pa")[sl] = out.metrics["max_von_mises_pa"]
    if study.fatigue:
        for name in ("fatigue_damage_per_hour", "fatigue_hot_spot_x_m"):
            arr(f"metric_{name}")[sl] = out.metrics[name]
    arr("failure_time")[sl] = out.failure_time
    arr("batch_wall_time")[b] = out.wall_time_s
    arr("status")[sl] = out.status  # last: marks the batch done


__all__ = [
    "TIME_CHUNK",
    "create_arrays",
    "differing_fields",
    "normalised_spec",
    "open_group",
    "open_store",
    "write_batch",
]

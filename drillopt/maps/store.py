"""The Zarr store of an operating map: its layout, creation, resume check and batch writes.

Layout (Zarr v3 group, readable with ``xarray.open_zarr``): attrs ``drillopt_map`` (the map's
plain-data spec, :meth:`drillopt.maps.study.MapStudy.spec`), ``map_key`` (its hash) and
``critical_bit_force_n``; arrays ``bit_force`` (wob), ``rotary_speed`` (rpm),
``hook_load_deviation`` and ``hook_load`` (wob, run), and per run ``status``, ``failure_time``
and one ``metric_<name>`` per window metric of the engine (wob, rpm, run), and with stresses
one per figure of :data:`drillopt.lateral.stress.SUMMARY_KEYS` (``metric_max_von_mises_pa``,
...; the spec's ``metrics`` lists them all, and its ``stresses`` is True); ``row_compute_time``
(wob) sums the wall time of the batches of each row. Run 0 of a cell is the nominal hook load,
run k + 1 realisation k.

Only the process that runs the map writes the store; each batch is written when it arrives and
marked done last (its ``status`` entries, -1 until then), so a map killed at any moment leaves a
store whose done runs are complete. The batch size is not part of the map's identity: a map may
be resumed with another batch size or number of workers.

The checks on resume and the messages are those of the Monte Carlo store
(:func:`drillopt.uq.store.differing_fields`).
"""

from __future__ import annotations

import os

import numpy as np

from drillopt.maps.study import MapStudy
from drillopt.maps.worker import MapBatch
from drillopt.uq.scenarios import STATUS
from drillopt.uq.store import differing_fields, open_group

__all__ = ["create_map_arrays", "open_map_store", "write_map_batch"]


def open_map_store(
    path: str | os.PathLike[str] | None, study: MapStudy, resume: bool, critical: float
):
    """The store of ``study``: new (in memory when ``path`` is None), or reopened with
    ``resume`` after checking that it holds the same map.

    Raises
    ------
    FileExistsError
        ``path`` holds a map (or anything) and ``resume`` is False.
    ValueError
        On resume, the store holds another map (the differing fields are named).
    """
    key = study.key()
    group, created = open_group(
        path,
        resume,
        key,
        ("map_key", "drillopt_map"),
        differing=lambda old: differing_fields(old, study.spec()),
    )
    if not created:
        return group
    create_map_arrays(group, study)
    group.attrs.update(
        {
            "drillopt_map": study.spec(),
            "map_key": key,
            "critical_bit_force_n": float(critical),
        }
    )
    return group


def create_map_arrays(group, study: MapStudy) -> None:
    """The arrays of the layout, filled with their "not run" values."""
    n_w, n_r = study.shape
    R = study.runs

    def arr(name, shape, chunks, dtype, fill, dims, units=""):
        return group.create_array(
            name,
            shape=shape,
            chunks=chunks,
            dtype=dtype,
            fill_value=fill,
            dimension_names=dims,
            attributes={"units": units},
        )

    cell = ((n_w, n_r, R), (1, n_r, R), ("wob", "rpm", "run"))
    arr("bit_force", (n_w,), (n_w,), "f8", np.nan, ("wob",), "N")[:] = study.bit_forces
    arr("rotary_speed", (n_r,), (n_r,), "f8", np.nan, ("rpm",), "rad/s")[:] = study.rotary_speeds
    dev = study.deviations()
    arr("hook_load_deviation", (n_w, R), (n_w, R), "f8", np.nan, ("wob", "run"), "N")[:] = dev
    w2 = study.case.hook_load.maximum
    hook = w2 - np.asarray(study.bit_forces)[:, None] + dev
    arr("hook_load", (n_w, R), (n_w, R), "f8", np.nan, ("wob", "run"), "N")[:] = hook
    arr("status", *cell[:2], "i1", STATUS["not run"], cell[2])
    arr("failure_time", *cell[:2], "f8", np.nan, cell[2], "s")
    for name in study.metric_names:
        arr(f"metric_{name}", *cell[:2], "f8", np.nan, cell[2])
    arr("row_compute_time", (n_w,), (n_w,), "f8", 0.0, ("wob",), "s")


def write_map_batch(group, study: MapStudy, out: MapBatch) -> None:
    """Write one batch; its ``status`` entries last (they mark it done)."""
    j, r = study.column_cell(out.columns)
    i = np.full(j.shape, out.row)
    for name in study.metric_names:
        group[f"metric_{name}"].vindex[i, j, r] = out.metrics[name]
    group["failure_time"].vindex[i, j, r] = out.failure_time
    wall = group["row_compute_time"]
    wall[out.row] = float(wall[out.row]) + out.wall_time_s
    group["status"].vindex[i, j, r] = out.status  # last: marks the batch done

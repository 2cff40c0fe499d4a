"""Random matrices in runs (the ``model_matrices`` input): the realisations' matrices, the
kernel with a run's own matrices against the NumPy reference, and Monte Carlo over them.

One kernel is compiled: the states-kept batch of one with the dense constants, against the NumPy
reference (the compiled path of a run's own matrices; the seed case on a basis of 6 modes). The
other runs (0.4 s of simulated time) check that two paths give the same numbers (the dense and
sparse constants, 1 or 2 workers) and are on CasADi's virtual machine, whose bits the compiled
kernels equal (tests/test_dynamics_consistency.py, tests/test_lane_kernel.py): 0.1 s a run
there, against about 14 s of compiling each of the two kernels they needed.
"""

from __future__ import annotations

import numpy as np
import pytest

from drillopt.dynamics.reference import NumpyReference
from drillopt.dynamics.simulation import simulator
from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.case import Basis
from drillopt.io.casefile import load_case
from drillopt.uq.inputs import matrix_blocks, realisation_matrices, uncertain_inputs
from drillopt.uq.montecarlo import run_montecarlo
from drillopt.uq.study import MonteCarloStudy

OPTS = DynamicsOptions(dt=2e-3, t_end=0.4, random_matrices=True)
DELTAS = (0.1, 0.2, 0.1)


@pytest.fixture(scope="module")
def case():
    return load_case("ritto2009")


@pytest.fixture(scope="module")
def sim(case):
    return simulator(case, OPTS, compile_rollout=False)


def _nominal(sim):
    p = sim.parameters(hook_load_deviation=2e3)
    ref = NumpyReference(sim.system, p)
    return p, ref.M, ref.C, ref.K


@pytest.fixture(scope="module")
def nominal(sim):
    return _nominal(sim)


@pytest.fixture(scope="module")
def small_sim(case):
    """The seed case on a basis of 6 modes (1 axial, 1 torsional, 2 lateral, 2 rigid), for the
    compiled kernel: it compiles in a fraction of the full basis' time (about 14 s of CPU
    there), on the same code path (the constants of a run's own matrices)."""
    small = case.replace(basis=Basis(axial=1, torsional=1, lateral=2, rigid=2))
    return simulator(small, OPTS, compile_rollout=False)


def test_entry_and_errors():
    (u,) = uncertain_inputs([{"parameter": "model_matrices", "delta_M": 0.1, "delta_K": 0.2}])
    assert u.deltas == (0.1, 0.0, 0.2) and u.enters == "batch"
    assert u.law.support == (0.0, 1.0)
    with pytest.raises(ValueError, match=r"uncertain\[0\].support: unknown key"):
        uncertain_inputs([{"parameter": "model_matrices", "delta_M": 0.1, "support": [0, 1]}])
    with pytest.raises(ValueError, match=r"uncertain\[0\].delta_M: got no dispersion > 0"):
        uncertain_inputs([{"parameter": "model_matrices"}])
    with pytest.raises(ValueError, match=r"uncertain\[0\].delta_C: got 1.5"):
        uncertain_inputs([{"parameter": "model_matrices", "delta_C": 1.5}])


def test_realisation_matrices_keep_the_structure(nominal):
    """Deterministic in u; the exact zeros between the nominal's blocks, the rigid modes' zero
    rows of K and the skew-symmetric part kept; each symmetric part positive semi-definite;
    every block changed."""
    _, M, C, K = nominal
    a = realisation_matrices(0.3, DELTAS, M, C, K)
    b = realisation_matrices(0.3, DELTAS, M, C, K)
    c = realisation_matrices(0.7, DELTAS, M, C, K)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.allclose(a[2], c[2])
    blocks = matrix_blocks(M, C, K)
    assert len(blocks) >= 3  # axial, torsional, lateral blocks of the straight string
    pattern = (np.abs(M) + np.abs(C) + np.abs(K)) > 0
    for nom, rnd in zip((M, C, K), a, strict=True):
        assert np.all(rnd[~pattern] == 0)  # no coupling the nominal does not have
        np.testing.assert_allclose(rnd - rnd.T, nom - nom.T, atol=1e-12 * np.abs(nom).max())
        sym = 0.5 * (rnd + rnd.T)
        assert np.linalg.eigvalsh(sym).min() >= -1e-9 * np.abs(sym).max()
        for idx in blocks:
            if np.any(nom[np.ix_(idx, idx)]):
                assert not np.allclose(rnd[np.ix_(idx, idx)], nom[np.ix_(idx, idx)])
    # the rigid modes (rows of K below 1e-12 of its largest entry: the randmat rank rule) stay
    # rigid: the random part of their rows is exactly zero
    rigid = np.flatnonzero(np.abs(K).max(axis=1) <= 1e-12 * np.abs(K).max())
    assert rigid.size >= 1
    np.testing.assert_array_equal(a[2][rigid], 0.5 * (K - K.T)[rigid])


def test_realisations_average_to_the_nominal(nominal):
    """E{M_rand} = M: the sample mean of 400 realisations within 4 standard errors of the
    nominal, entry by entry, on the mass matrix (its blocks' germs)."""
    _, M, C, K = nominal
    us = np.random.default_rng(5).random(400)
    draws = np.array([realisation_matrices(u, (0.2, 0.0, 0.0), M, C, K)[0] for u in us])
    mean, se = draws.mean(axis=0), draws.std(axis=0, ddof=1) / np.sqrt(len(us))
    live = se > 0
    assert np.all(np.abs(mean - M)[live] <= 4 * se[live] + 1e-12)
    assert np.all(draws[:, ~live] == M[~live])


def test_kernel_with_own_matrices_against_numpy(small_sim):
    """A run with its own random matrices: the compiled kernel (NumPy setup of the constants)
    against the NumPy reference's rollout with the same matrices, 150 steps, 1e-10 (the small
    basis of ``small_sim``)."""
    sim = small_sim
    p, M, C, K = _nominal(sim)
    assert len(matrix_blocks(M, C, K)) >= 3  # axial, torsional and lateral blocks
    mats = realisation_matrices(0.42, DELTAS, M, C, K)
    eng = sim.engine(True)
    run = eng.run(p[None, :], n_steps=150, matrices=mats)
    ref = NumpyReference(sim.system, p, matrices=mats)
    X, _, _, conv = ref.run(150)
    assert conv.all()
    n3 = X.shape[1]
    got = run.series["state"][0, 1:, :n3]
    scale = np.abs(X).max(axis=0)
    scale[scale == 0] = 1.0
    assert np.max(np.abs(got - X) / scale) < 1e-10
    # the nominal matrices give the run without its own (dense constants from the setup)
    a = eng.run(p[None, :], n_steps=150, matrices=(M, C, K)).series["rop"]
    b = eng.run(p[None, :], n_steps=150).series["rop"]
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)


def test_dense_and_sparse_kernels_agree_bit_for_bit(case):
    """The dense constants of random_matrices add explicit zeros only: the same bits."""
    a = simulator(case, DynamicsOptions(t_end=0.4), compiler=None).run().dataset["rop"].values
    b = simulator(case, OPTS, compiler=None).run().dataset["rop"].values
    np.testing.assert_array_equal(a, b)


def test_own_matrices_need_the_dense_system(case, nominal):
    p, M, C, K = nominal
    eng = simulator(case, DynamicsOptions(t_end=0.4), compiler=None).engine(False)
    with pytest.raises(ValueError, match="options.random_matrices = True"):
        eng.run(p[None, :], matrices=(M, C, K))


def test_montecarlo_over_random_matrices(case):
    """The study turns the option on, stores the selectors, and gives the same numbers on 1 or
    2 workers; the matrices change the runs."""
    ins = uncertain_inputs([{"parameter": "model_matrices", "delta_M": 0.1, "delta_K": 0.1}])
    opts = DynamicsOptions(dt=2e-3, t_end=0.4)
    a = MonteCarloStudy(case, sigma=5e3, samples=4, seed=2, options=opts, inputs=ins)
    assert a.options.random_matrices and a.single_batches
    ra = run_montecarlo(a, executor="serial", compiler=None)
    rb = run_montecarlo(a, executor="processes", workers=2, compiler=None)
    m = "metric_mean_rop_m_per_s"
    np.testing.assert_array_equal(ra.group[m][:], rb.group[m][:])
    np.testing.assert_array_equal(ra.group["input_model_matrices"][:], a.input_values()[:, 0])
    plain = run_montecarlo(
        MonteCarloStudy(case, sigma=5e3, samples=4, seed=2, options=opts),
        executor="serial",
        compiler=None,
    )
    assert not np.allclose(ra.group[m][:], plain.group[m][:], rtol=1e-9)

"""Shapes, dtypes and normalisation of the arrays; the npz and CSV outputs
of the command; the deep-tail option."""

import math

import numpy as np
import pytest

import granular

SMALL = dict(dim=2, restitution=0.9, particles=1000, replicas=2, collisions=40, blocks=4, seed=2)


@pytest.fixture(scope="module")
def res():
    return granular.estimate(**SMALL)


def test_phi_table_shapes_and_dtypes(res):
    phi = res.phi
    n = len(phi.z)
    assert n > 10
    for name in ["z_lo", "z_hi", "z", "phi", "stderr", "reduced", "reduced_stderr", "maxwell",
                 "ratio_to_maxwell", "ratio_stderr"]:
        a = getattr(phi, name)
        assert a.shape == (n,) and a.dtype == np.float64, name
    assert phi.count.dtype == np.uint64 and phi.count.shape == (n,)
    assert np.all(phi.count > 0)
    assert np.all(np.diff(phi.z) > 0) and np.all(phi.z_lo < phi.z_hi)
    assert np.all((phi.z_lo <= phi.z) & (phi.z <= phi.z_hi))


def test_phi_integrates_to_one(res):
    # φ is the probability density of z: Σ φ Δz = 1 up to rounding of the sum
    total = np.sum(res.phi.phi * (res.phi.z_hi - res.phi.z_lo))
    assert abs(total - 1.0) < 1e-12
    # and the counts are every sampled value of z
    assert int(res.phi.count.sum()) == res.samples.z_values


def test_to_dict_is_plain(res):
    d = res.to_dict()
    assert isinstance(d["phi"]["z"], np.ndarray)
    assert d["a2"].keys() == {"value", "stderr"}
    assert d["parameters"]["particles"] == 1000
    d["a2"]["value"] = 99.0  # a copy
    assert res.a2.value != 99.0


def test_estimates(res):
    assert isinstance(res.a2, granular.Estimate)
    v, s = res.haff_a
    assert v > 0 and s > 0
    assert math.isnan(res.zeta_t.value)  # scaled HCS: no energy balance


def test_deep_option_returns_deep_arrays():
    r = granular.estimate(dim=3, restitution=0.5, model="maxwell", particles=2000, replicas=2,
                          collisions=200, blocks=4, seed=3,
                          deep=dict(depth=1e-6, tracers=200, pilot=10))
    d = r.deep
    assert d is not None
    n = len(d.phi.z)
    assert n > 0 and d.phi.phi.shape == (n,) and d.phi.count.dtype == np.uint64
    assert d.levels.z.ndim == 1 and d.levels.z.size >= 1
    assert isinstance(d.stationary, bool)
    assert isinstance(d.short_blocks, bool)
    a = r.tail.asymptote
    if "error" not in a:
        assert {"value", "stat_err", "sys_err", "converged"} <= set(a.keys())
    assert granular.estimate(**SMALL).deep is None


def test_npz_and_csv_of_the_command(run_cli, tmp_path):
    npz, csv = tmp_path / "phi.npz", tmp_path / "phi.csv"
    args = ["tail", "--dim", "2", "--restitution", "0.9", "--particles", "1000", "--replicas", "2",
            "--collisions", "40", "--blocks", "4", "--seed", "2"]
    doc, _ = run_cli(*args, extra=("--npz", str(npz), "--csv", str(csv)))
    res = granular.estimate(**SMALL)
    saved = np.load(npz)
    for k in ["z", "phi", "stderr", "z_lo", "z_hi", "count"]:
        assert np.array_equal(saved[k], getattr(res.phi, k)), k
    assert saved["count"].dtype == np.uint64
    text = csv.read_text().splitlines()
    assert text[0].startswith("# granular ") and text[0].endswith(": tail")
    assert text[1].startswith("# command line: granular tail")
    assert text[2].startswith("# parameters: {")
    assert text[3].startswith("z_lo,z_hi,z,count,phi")
    table = np.loadtxt(csv, delimiter=",", skiprows=4)
    assert table.shape == (len(res.phi.z), 11)
    assert np.array_equal(table[:, 4], res.phi.phi)
    named = np.genfromtxt(csv, delimiter=",", names=True, skip_header=3)
    assert np.array_equal(named["phi"], res.phi.phi)

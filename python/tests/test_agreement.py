"""The Python functions give the numbers of the `granular` command, bit for
bit, for the same seed and parameters (JSON numbers are written with the
shortest round-trip representation, so float equality is bit equality)."""

import math

import numpy as np

import granular


def same(x, y):
    """Bit-equal floats; JSON null is None (a NaN in an Estimate)."""
    if y is None:
        return x is None or (isinstance(x, float) and math.isnan(x))
    return x == y and type(y)(x) == y


def same_est(e, j):
    return same(e.value, j["value"]) and same(e.stderr, j["stderr"])


TAIL = dict(dim=3, restitution=0.7, particles=2000, replicas=2, collisions=60, blocks=4, seed=7)


def tail_args(p):
    return [
        "tail",
        "--dim", str(p["dim"]), "--restitution", str(p["restitution"]),
        "--particles", str(p["particles"]), "--replicas", str(p["replicas"]),
        "--collisions", str(p["collisions"]), "--blocks", str(p["blocks"]),
        "--seed", str(p["seed"]),
    ]


def test_estimate_equals_tail_json(run_cli):
    doc, _ = run_cli(*tail_args(TAIL))
    r = granular.estimate(**TAIL, threads=1)
    for k in ["a2", "a3", "a2_moments", "haff_a", "haff_a_reduced", "zeta_over_omega",
              "omega_over_sqrt_t", "temperature"]:
        assert same_est(getattr(r, k), doc[k]), k
    rows = doc["phi"]
    assert len(rows) == len(r.phi.z)
    for name in ["z", "phi", "stderr", "z_lo", "z_hi", "reduced", "maxwell",
                 "ratio_to_maxwell", "ratio_stderr"]:
        col = getattr(r.phi, name)
        assert all(same(float(x), row[name]) for x, row in zip(col, rows)), name
    assert [int(c) for c in r.phi.count] == [row["count"] for row in rows]
    assert r.samples.collisions == doc["samples"]["collisions"]
    assert r.samples.z_values == doc["samples"]["z_values"]
    for k in ["slope", "intercept"]:
        assert same_est(getattr(r.tail, k), doc["tail"][k]), k
    assert same(r.depth.z, doc["depth"]["z"]) and same(r.depth.phi, doc["depth"]["phi"])
    ls = doc["local_slope"]
    assert all(same(float(a), b["slope"]) for a, b in zip(r.local_slope.slope, ls))
    for k, v in doc["theory"].items():
        if isinstance(v, dict):
            assert same_est(getattr(r.theory, k), v), k
        else:
            assert same(getattr(r.theory, k), v), k
    # the whole document, its tables as arrays (above), timing aside
    d = r.to_dict()
    for k in ["phi", "local_slope", "timing"]:
        d.pop(k)
        doc.pop(k)
    assert d == doc


def test_estimate_does_not_depend_on_threads():
    a = granular.estimate(**TAIL, threads=1)
    b = granular.estimate(**TAIL, threads=2)
    assert a.a2 == b.a2 and np.array_equal(a.phi.phi, b.phi.phi)


def test_white_noise_equals_tail_json(run_cli):
    p = dict(TAIL, restitution=0.8)
    doc, _ = run_cli(*tail_args(p), "--drive", "white-noise")
    r = granular.estimate(**p, drive="white-noise")
    for k in ["a2", "temperature", "zeta_t", "injection"]:
        assert same_est(getattr(r, k), doc[k]), k


def test_cool_equals_cli_json(run_cli):
    doc, _ = run_cli("cool", "--dim", "3", "--particles", "3000", "--replicas", "3",
                     "--collisions", "10", "--samples", "30", "--seed", "5")
    r = granular.cool(3, particles=3000, replicas=3, collisions=10, samples=30, seed=5)
    for k in ["haff_a", "t0_temperature", "a2_window", "a3_window"]:
        assert same_est(getattr(r.fit, k), doc["fit"][k]), k
    assert r.fit.error_kind == doc["fit"]["error_kind"] == "replica-scatter"
    assert same(r.theory.haff_a, doc["theory"]["haff_a"])
    assert same(r.fit.t_min, doc["fit"]["t_min"])
    tr = doc["trace"]
    assert len(r.trace.t) == len(tr)
    for name in ["t", "collisions_per_particle", "temperature", "temperature_stderr", "a2"]:
        col = getattr(r.trace, name)
        assert all(same(float(x), p[name]) for x, p in zip(col, tr)), name
    d = r.to_dict()
    for k in ["trace", "timing"]:
        d.pop(k)
        doc.pop(k)
    assert d == doc


def test_md_equals_cli_json(run_cli, tmp_path):
    # long enough to pass two synchronisation points (every 50 collisions per particle)
    args = ["md", "--particles", "300", "--container", "box", "--packing-fraction", "0.1",
            "--restitution", "0.95", "--collisions", "120", "--seed", "3"]
    npz = tmp_path / "md.npz"
    doc, _ = run_cli(*args, extra=("--npz", str(npz)))
    r = granular.md(2, particles=300, container="box", packing_fraction=0.1,
                    restitution=0.95, collisions=120, seed=3)
    assert r.collisions == doc["collisions"] and r.events == doc["events"]
    assert same(r.time, doc["time"]) and same(r.temperature, doc["temperature"])
    tr = doc["trace"]
    assert len(r.trace.t) == len(tr)
    assert all(same(float(x), p["temperature"]) for x, p in zip(r.trace.temperature, tr))
    assert same_est(r.fit.haff_a, doc["fit"]["haff_a"])
    saved = np.load(npz)
    for k in ["positions", "velocities", "particle_collisions", "window_collisions"]:
        assert np.array_equal(saved[k], getattr(r.state, k)), k
    assert np.array_equal(saved["temperature"], r.trace.temperature)
    d = r.to_dict()
    for k in ["trace", "state", "timing"]:
        d.pop(k, None)
        doc.pop(k, None)
    assert d == doc


def test_phase_equals_cli_json(run_cli):
    # (the quick preset: the default, standard, adds adaptive rounds of runs)
    flags = ["--quick", "--points", "2", "--collisions", "40", "--bootstrap", "40", "--seed", "3"]
    doc, _ = run_cli("phase", *flags, "--threads", "1")
    r = granular.phase("quick", points=2, collisions=40, bootstrap=40, seed=3, threads=2)
    d = r.to_dict()
    table = d.pop("table")
    d.pop("timing")
    doc.pop("timing")
    # the whole document: points, boundary fits with their bootstrap, runs
    assert d == doc
    rows = doc["points"] + doc["controls"]["elastic"]
    assert r.table.phase == [p["phase"] for p in rows]
    for name in ["restitution", "one_minus_r", "control", "window", "confidence"]:
        col = table[name]
        assert col.dtype == np.float64 and col.shape == (len(rows),), name
        assert all(same(float(x), p[name]) for x, p in zip(col, rows)), name
    assert r.samples.runs == 2 * 2 * 2 + 2 * 2  # points x replicas, and the elastic column

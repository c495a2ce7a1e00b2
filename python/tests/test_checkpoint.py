"""Checkpoints from Python: a run interrupted (here by its progress
callback) writes its checkpoint, and resume() continues it to the result of
the uninterrupted run, bit for bit; the command's checkpoints resume in
Python and Python's in the command; progress reaches 1."""

import json
import subprocess

import pytest

import granular

TAIL = dict(dim=2, restitution=0.7, particles=1000, replicas=2, collisions=400, blocks=4,
            seed=11)


def plain(r):
    d = r.to_dict()
    d.pop("timing")
    return json.loads(json.dumps(d, default=lambda a: a.tolist()))


def interrupted_after(calls):
    seen = []

    def cb(f):
        seen.append(f)
        if len(seen) == calls:
            raise KeyboardInterrupt

    return cb, seen


def test_progress_reaches_one_and_increases():
    seen = []
    granular.cool(particles=2000, replicas=2, collisions=10, samples=20, progress=seen.append)
    assert seen and seen[-1] == 1.0
    assert all(a <= b for a, b in zip(seen, seen[1:]))


@pytest.mark.parametrize("study", ["estimate", "cool", "md", "phase"])
def test_interrupted_run_resumes_to_the_uninterrupted_result(study, tmp_path):
    run = {
        "estimate": lambda **k: granular.estimate(**TAIL, threads=1, **k),
        "cool": lambda **k: granular.cool(3, particles=4000, replicas=2, collisions=30,
                                          samples=30, seed=5, **k),
        "md": lambda **k: granular.md(particles=300, container="box", packing_fraction=0.1,
                                      restitution=0.95, collisions=400, seed=3, **k),
        "phase": lambda **k: granular.phase(points=2, collisions=40, bootstrap=40, seed=3,
                                            threads=1, **k),
    }[study]
    expected = plain(run())
    ck = tmp_path / "run.ck"
    # interrupted after the first step: acted on after the second
    cb, seen = interrupted_after(1)
    with pytest.raises(KeyboardInterrupt):
        run(checkpoint=str(ck), progress=cb)
    assert ck.exists(), "the interrupted run wrote its checkpoint"
    assert seen[-1] < 1.0
    resumed = granular.resume(str(ck))
    assert type(resumed).__name__ == {"estimate": "HcsResult", "cool": "CoolResult",
                                      "md": "MdResult", "phase": "PhaseResult"}[study]
    assert plain(resumed) == expected


def test_checkpoints_cross_between_the_command_and_python(run_cli, granular_bin, tmp_path):
    args = ["tail", "--dim", "2", "--restitution", "0.7", "--particles", "1000",
            "--replicas", "2", "--collisions", "400", "--blocks", "4", "--seed", "11",
            "--threads", "1"]
    doc, full = run_cli(*args)
    doc.pop("timing")
    # the command's checkpoint, resumed in Python
    ck = tmp_path / "cli.ck"
    subprocess.run([str(granular_bin), *args, "--quiet", "--checkpoint", str(ck),
                    "--checkpoint-every", "0.000001"], check=True, capture_output=True)
    r = plain(granular.resume(str(ck)))
    for k in ["phi", "local_slope"]:
        r.pop(k)
        doc.pop(k)
    assert r == doc
    # Python's checkpoint, resumed by the command
    pk = tmp_path / "py.ck"
    cb, _ = interrupted_after(1)
    with pytest.raises(KeyboardInterrupt):
        granular.estimate(**TAIL, threads=1, checkpoint=str(pk), progress=cb)
    p = subprocess.run([str(granular_bin), "resume", str(pk), "--quiet"], capture_output=True,
                       text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    # a Python checkpoint names no output files: the summary is the
    # uninterrupted run's (its last line, the wall-clock time, aside)
    assert p.stdout.splitlines()[:-1] == full.stdout.splitlines()[:-1]

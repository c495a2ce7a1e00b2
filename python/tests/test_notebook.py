"""examples/tutorial.ipynb, executed headless (nbclient) on the installed
package, and the guide's page of it (docs/guide/src/tutorials/notebook.md):

* every cell runs without an error;
* its three figures are written to the guide's images
  (docs/guide/src/images/notebook-*.png), which the page shows: the
  rendered guide shows what the notebook draws now (a changed figure shows
  in ``git status``);
* the lines it prints are those stored in the committed notebook (what a
  reader sees without running it) and every line of the page's ``text``
  blocks is one of them: the numbers the page quotes are the notebook's.

``GRANULAR_UPDATE_NOTEBOOK=1`` writes the executed notebook back to
examples/tutorial.ipynb (after a change of the numbers; the page's quoted
lines are then updated by hand).
"""

import os
import pathlib
import re

import nbclient
import nbformat

ROOT = pathlib.Path(__file__).resolve().parents[2]
NOTEBOOK = ROOT / "examples" / "tutorial.ipynb"
IMAGES = ROOT / "docs" / "guide" / "src" / "images"
PAGE = ROOT / "docs" / "guide" / "src" / "tutorials" / "notebook.md"
FIGURES = ["notebook-haff-law.png", "notebook-haff.png", "notebook-tail.png"]


def printed(nb):
    """The lines the code cells print (stdout), in order."""
    return [line for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
            if o.get("output_type") == "stream" and o.get("name") == "stdout"
            for line in o.get("text", "").splitlines() if line.strip()]


def quoted():
    """The lines of the page's ``text`` blocks."""
    text = PAGE.read_text(encoding="utf-8")
    blocks = re.findall(r"^```text\n(.*?)^```", text, re.M | re.S)
    return [line for b in blocks for line in b.splitlines() if line.strip()]


def test_the_tutorial_notebook_runs_and_the_guide_shows_its_output(tmp_path):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    stored = printed(nb)
    setup = [c for c in nb.cells if c.cell_type == "code" and "SAVE = None" in c.source]
    assert len(setup) == 1, "the notebook's first cell sets SAVE = None"
    setup[0].source = setup[0].source.replace("SAVE = None", f"SAVE = {str(IMAGES)!r}")
    before = {f: (IMAGES / f).stat().st_mtime_ns if (IMAGES / f).exists() else 0
              for f in FIGURES}
    client = nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", record_timing=False,
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors, errors
    for f in FIGURES:
        png = IMAGES / f
        assert png.stat().st_mtime_ns > before[f], f"{f} was not written by the notebook"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    fresh = printed(nb)
    if os.environ.get("GRANULAR_UPDATE_NOTEBOOK") == "1":
        setup[0].source = setup[0].source.replace(f"SAVE = {str(IMAGES)!r}", "SAVE = None")
        nbformat.write(nb, NOTEBOOK)
        stored = fresh
    assert fresh == stored, (
        "the committed notebook shows other numbers than it prints now: rerun with "
        "GRANULAR_UPDATE_NOTEBOOK=1 and commit examples/tutorial.ipynb\n"
        + "\n".join(f"- {a}\n+ {b}" for a, b in zip(stored, fresh) if a != b))
    lines = quoted()
    assert len(lines) >= 3, "the notebook page quotes the notebook's numbers in text blocks"
    missing = [line for line in lines if line not in fresh]
    assert not missing, f"{PAGE.name} quotes lines the notebook does not print: {missing}"

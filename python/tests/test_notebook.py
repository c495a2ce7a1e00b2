"""examples/tutorial.ipynb, executed headless (nbclient) on the installed
package: every cell must run without an error, and the figures it draws
must be made (three, one per question)."""

import pathlib

import nbclient
import nbformat

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_the_tutorial_notebook_runs(tmp_path):
    nb = nbformat.read(ROOT / "examples" / "tutorial.ipynb", as_version=4)
    # the figures go to the temporary folder, not the guide's images
    for cell in nb.cells:
        if cell.cell_type == "code" and cell.source.startswith("import math"):
            cell.source = cell.source.replace("SAVE = None", f"SAVE = {str(tmp_path)!r}")
    client = nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors, errors
    made = sorted(p.name for p in tmp_path.glob("notebook-*.png"))
    assert made == ["notebook-haff-law.png", "notebook-haff.png", "notebook-tail.png"], made

"""The Python blocks of the README and of the user guide (docs/guide), run.

Each page's blocks run in document order in one namespace (a tutorial's
state), in a temporary folder; the page's ``sh,run`` blocks run before the
Python blocks that follow them (they write the files those read), with the
command of ``GRANULAR_BIN`` on the ``PATH``. ``python,no_run`` blocks are
compiled only (long runs). tests/guide.rs checks that every block has a
known language and runs the shell blocks; this file runs the Python ones.
"""

import os
import pathlib
import re
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```[ \t]*$", re.M | re.S)


def pages():
    out = [ROOT / "README.md"]
    out += sorted((ROOT / "docs" / "guide" / "src").rglob("*.md"))
    return out


def blocks(path):
    text = path.read_text(encoding="utf-8")
    return [(m.group(1).strip(), m.group(2), text[: m.start()].count("\n") + 1)
            for m in FENCE.finditer(text)]


PAGES = [p for p in pages() if any(lang.startswith("python") for lang, _, _ in blocks(p))]


def test_pages_with_python_blocks_exist():
    names = {p.name for p in PAGES}
    assert {"README.md", "haff-a.md", "outputs.md"} <= names, names


def _bin_dir(tmp_path):
    binary = os.environ.get("GRANULAR_BIN") or str(ROOT / "target" / "release" / "granular")
    assert os.path.exists(binary), f"the command {binary} is not built (GRANULAR_BIN)"
    d = tmp_path / "bin"
    d.mkdir()
    (d / "granular").symlink_to(binary)
    return d


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_python_blocks_run(page, tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PATH"] = f"{_bin_dir(tmp_path)}:{env.get('PATH', '')}"
    namespace = {"__name__": "__guide__"}
    found = blocks(page)
    last_python = max(k for k, (lang, _, _) in enumerate(found) if lang.startswith("python"))
    for k, (lang, code, line) in enumerate(found):
        where = f"{page.relative_to(ROOT)}:{line}"
        if lang == "sh,run" and k < last_python:
            r = subprocess.run(["bash", "-euo", "pipefail", "-c", code], cwd=work, env=env,
                               capture_output=True, text=True)
            assert r.returncode == 0, f"{where}: {r.stderr}"
        elif lang == "python":
            exec(compile(code, where, "exec"), namespace)
        elif lang == "python,no_run":
            compile(code, where, "exec")

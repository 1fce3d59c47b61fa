"""The documentation names only what exists, and its generated pages cannot drift.

* The README and every page of ``docs/`` name only paths, verbs and flags that exist
  (issue 26, item 11); the design notes are ``docs/design.md`` (issue 25, item 4), and no
  file cites a ``DESIGN.md`` outside the repository.
* ``mkdocs build --strict`` succeeds (every link resolves), and the pages that
  ``docs/hooks.py`` generates list every dimension, variable and global attribute of every
  schema in ``data_schema/`` and a section for every ``benchmarks/results/*.json`` and
  ``experiments/results/*.json``, read
  here from the JSON files themselves.
"""
from __future__ import annotations

import html
import itertools
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from _docs_helpers import REPO, doc_pages

README = (REPO / "README.md").read_text()
#: the README and the hand-written pages of docs/ (the design notes are a copy: not checked)
TEXTS = {str(p.relative_to(REPO)): p.read_text() for p in doc_pages()}
ALL = "\n".join(TEXTS.values())


def _expand(path: str) -> list[str]:
    """``data_schema/raw.{json,cdl}`` -> both names."""
    m = re.search(r"\{([^}]*)\}", path)
    if not m:
        return [path]
    return list(itertools.chain.from_iterable(
        _expand(path[:m.start()] + alt + path[m.end():]) for alt in m.group(1).split(",")))


def _doc_paths() -> list[str]:
    pat = r"`((?:grandata|tests|benchmarks|experiments|data_schema|notebooks|docs)/[^`\s]*)`"
    found = set(re.findall(pat, ALL))
    found |= set(re.findall(r"\(((?:benchmarks|experiments)/results/[^)\s]+)\)", ALL))
    return sorted(p for p in found if "<" not in p)


@pytest.mark.parametrize("path", _doc_paths())
def test_every_path_the_docs_name_exists(path: str) -> None:
    for p in _expand(path):
        assert list(REPO.glob(p.rstrip("/"))) or (REPO / p).exists(), p


def _commands() -> list[str]:
    """Every `grandata VERB ...` in inline code and in the shell blocks of the docs."""
    cmds = [c for c in re.findall(r"`(grandata [^`]+)`", ALL)]
    for block in re.findall(r"```bash\n(.*?)```", ALL, re.S):
        cmds += [ln.strip() for ln in block.replace("\\\n", " ").splitlines()
                 if ln.strip().startswith("grandata ")]
    cmds += [m for ln in ALL.splitlines() if ln.startswith("| `grandata ")
             for m in re.findall(r"`(grandata [^`]+)`", ln.replace("\\|", "|"))]
    return sorted(set(cmds))


@pytest.mark.parametrize("cmd", _commands())
def test_every_verb_and_flag_the_docs_name_exists(cmd: str) -> None:
    from grandata.cli import VERBS, build_parser

    words = cmd.split()
    verb = words[1]
    if verb.startswith("-"):  # global options first: grandata -q demo
        verb = next(w for w in words[1:] if not w.startswith("-"))
    if not re.fullmatch(r"[a-z]+", verb):  # a template: grandata VERB: error: ...
        return
    assert verb in VERBS, cmd
    known = build_parser(verb)._option_string_actions
    for flag in re.findall(r"(?<![\w-])(--?[a-zA-Z][\w-]*)", " ".join(words[2:])):
        assert flag in known, f"{cmd}: {flag} is not an option of grandata {verb}"


def test_the_design_notes_are_in_the_repository() -> None:
    """The design notes are ``docs/design.md``; nothing cites a ``DESIGN.md`` the repository
    does not hold (code, tests, benchmarks, experiments, schemas, notebooks, docs)."""
    assert (REPO / "docs" / "design.md").is_file()
    hits = []
    for p in itertools.chain(REPO.glob("grandata/**/*.py"), REPO.glob("benchmarks/**/*.py"),
                             REPO.glob("benchmarks/**/*.md"), REPO.glob("experiments/**/*"),
                             REPO.glob("data_schema/*"), REPO.glob("tests/**/*.py"),
                             REPO.glob("notebooks/*.py"), REPO.glob("docs/**/*.md"),
                             [REPO / "README.md", REPO / "mkdocs.yml"]):
        if p.name in ("test_docs.py", "test_report_as_read.py") \
                or not p.is_file():
            continue
        if "DESIGN.md" in p.read_text(errors="replace"):
            hits.append(str(p.relative_to(REPO)))
    assert hits == []


def test_the_docs_describe_the_demo_it_ships() -> None:
    from grandata.sim import load_scene

    scene = load_scene("demo")
    demo = (REPO / "docs" / "guide" / "demo.md").read_text()
    assert "400-particle" not in ALL
    assert "`grandata_demo/report/report.html`" in README  # where `grandata demo` writes it
    assert f"{scene.geometry.n_particles} disks" in demo


def test_the_readme_is_a_front_page() -> None:
    """<= 150 lines; its first code block holds the two commands (``.ci/run`` reads the
    test command from it), and it points into docs/."""
    assert len(README.splitlines()) <= 150
    first = re.search(r"```bash\n(.*?)```", README, re.S).group(1).splitlines()
    assert len(first) == 2 and first[0].endswith("grandata demo") and first[1].endswith("pytest")
    assert "docs/" in README


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The site, built as a user would: ``mkdocs build --strict`` at the root."""
    out = tmp_path_factory.mktemp("site")
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(out)],
                       cwd=REPO, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return out


def _text(page: Path) -> str:
    return html.unescape(re.sub(r"<[^>]+>", "", page.read_text()))


def test_the_file_reference_lists_every_name_of_every_schema(site: Path) -> None:
    ref = _text(site / "reference" / "files" / "index.html")
    schemas = sorted((REPO / "data_schema").glob("*.json"))
    assert schemas
    for p in schemas:
        s = json.loads(p.read_text())
        assert f"{s['name']} {s['version']}" in ref, p.name
        section = ref.split(f"{s['name']} {s['version']}", 1)[1]
        names = [*s["dims"], *s["variables"], *s.get("global_attributes", {})]
        missing = [n for n in names if not re.search(rf"(?<![\w]){re.escape(n)}(?![\w])", section)]
        assert missing == [], f"{p.name}: not in the reference: {missing}"
        for name, v in s["variables"].items():  # each variable's row carries its long_name
            assert v.get("long_name", "") in section, (p.name, name)


def test_the_benchmark_tables_cover_every_results_file(site: Path) -> None:
    tables = _text(site / "benchmarks" / "tables" / "index.html")
    files = sorted(itertools.chain((REPO / "benchmarks" / "results").glob("*.json"),
                                   (REPO / "experiments" / "results").glob("*.json")))
    assert files
    for p in files:
        assert str(p.relative_to(REPO)) in tables, p.name
        data = json.loads(p.read_text())
        if isinstance(data, dict):  # every top-level key of the file is shown
            assert all(k in tables for k in data), p.name

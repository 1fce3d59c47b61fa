"""The README names only what exists: paths, verbs and the verbs' flags (issue 26, item 11),
and no document points at a file the repository does not hold (``DESIGN.md`` lives outside
it)."""
from __future__ import annotations

import itertools
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()


def _expand(path: str) -> list[str]:
    """``data_schema/raw.{json,cdl}`` -> both names."""
    m = re.search(r"\{([^}]*)\}", path)
    if not m:
        return [path]
    return list(itertools.chain.from_iterable(
        _expand(path[:m.start()] + alt + path[m.end():]) for alt in m.group(1).split(",")))


def _readme_paths() -> list[str]:
    found = set(re.findall(r"`((?:grandata|tests|benchmarks|data_schema|notebooks)/[^`\s]*)`",
                           README))
    found |= set(re.findall(r"\((benchmarks/results/[^)\s]+)\)", README))
    return sorted(p for p in found if "<" not in p)


@pytest.mark.parametrize("path", _readme_paths())
def test_every_path_the_readme_names_exists(path: str) -> None:
    for p in _expand(path):
        assert list(REPO.glob(p.rstrip("/"))) or (REPO / p).exists(), p


def _commands() -> list[str]:
    """Every `grandata VERB ...` in inline code and in the README's shell blocks."""
    cmds = [c for c in re.findall(r"`(grandata [^`]+)`", README)]
    for block in re.findall(r"```bash\n(.*?)```", README, re.S):
        cmds += [ln.strip() for ln in block.replace("\\\n", " ").splitlines()
                 if ln.strip().startswith("grandata ")]
    cmds += [m for ln in README.splitlines() if ln.startswith("| `grandata ")
             for m in re.findall(r"`(grandata [^`]+)`", ln.replace("\\|", "|"))]
    return sorted(set(cmds))


@pytest.mark.parametrize("cmd", _commands())
def test_every_verb_and_flag_the_readme_names_exists(cmd: str) -> None:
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


def test_no_document_points_outside_the_repository() -> None:
    """DESIGN.md is the project's design notes, kept outside the repository: code and docs
    point at what the repository holds instead (the README, tests, benchmarks)."""
    hits = []
    for p in itertools.chain(REPO.glob("grandata/**/*.py"), REPO.glob("benchmarks/**/*.py"),
                             REPO.glob("benchmarks/**/*.md"), REPO.glob("data_schema/*"),
                             REPO.glob("tests/*.py"), [REPO / "README.md"],
                             REPO.glob("notebooks/*.py")):
        if p.name in ("test_docs.py", "test_report_fixes.py") or not p.is_file():
            continue
        if "DESIGN.md" in p.read_text(errors="replace"):
            hits.append(str(p.relative_to(REPO)))
    assert hits == []


def test_the_readme_describes_the_demo_it_ships() -> None:
    from grandata.sim import load_scene

    scene = load_scene("demo")
    assert "400-particle" not in README
    assert "`grandata_demo/report/report.html`" in README  # where `grandata demo` writes it
    assert f"{scene.geometry.n_particles} disks" in README or "200 disks" in README

"""The docs stay true to the code and to the repository: every ``file:function`` of docs/equations.md
exists, the README and every page keep to their word budgets, the README's links resolve, the home page is
the README (docs_hooks/readme_index.py), and nothing points outside the repository."""
import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = sorted((ROOT / "docs").glob("*.md"))


def _defined(path: Path, dotted: str) -> bool:
    nodes = ast.parse(path.read_text()).body
    for part in dotted.split("."):
        found = [n for n in nodes if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and n.name == part]
        if not found:
            return False
        nodes = found[0].body
    return True


def test_every_equation_entry_names_an_existing_function():
    text = (ROOT / "docs" / "equations.md").read_text()
    refs = sorted(set(re.findall(r"`([\w/]+\.py):([\w.]+)`", text)))
    assert len(refs) > 50, "the equations page lists the code of every paper equation and fact section"
    missing = [f"{f}:{name}" for f, name in refs if not (ROOT / f).is_file() or not _defined(ROOT / f, name)]
    assert not missing, f"docs/equations.md names code that does not exist: {missing}"
    files = re.findall(r"`((?:objectives|optimizers|surge_bench|analysis|tests)/[\w/]+\.(?:py|xml))`", text)
    assert not [f for f in files if not (ROOT / f).is_file()]


README_WORDS = 2200  # the README is the front door: what the project is, how to run it, where to read on
PAGE_WORDS = 6500  # a docs page: one subject; a longer one splits (as objectives.md did into its engine room)


def _words(text: str) -> int:
    return len(text.split())


def test_readme_keeps_its_word_budget_and_its_links_stay_in_the_repository():
    text = README.read_text()
    assert _words(text) <= README_WORDS, f"README.md: {_words(text)} words, the budget is {README_WORDS}"
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    assert links and not [t for t in links if "://" in t or t.startswith("/") or t.startswith("..")]
    assert not [t for t in links if not (ROOT / t.split("#")[0]).exists()], "a README link points to nothing"


def test_every_page_keeps_its_word_budget():
    over = {p.name: _words(p.read_text()) for p in PAGES if _words(p.read_text()) > PAGE_WORDS}
    assert not over, f"pages over {PAGE_WORDS} words: {over}"


def test_home_page_is_the_readme_not_a_copy():
    assert "README.md" in (ROOT / "docs" / "index.md").read_text() and len((ROOT / "docs" / "index.md").read_text()) < 400
    assert "docs_hooks/readme_index.py" in (ROOT / "mkdocs.yml").read_text()


def test_no_page_refers_outside_the_repository():
    outside = "/".join(("..", "shared"))  # spelled in parts so that `git grep` for it finds no tracked file
    for path in [README, *PAGES]:
        assert outside not in path.read_text(), f"{path.name} refers to a folder a clone does not have"

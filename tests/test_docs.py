"""The documentation stands alone and stays true: docs/decks.md is what the deck models
say, the README is short and keeps its set-up commands, docs/python.md's study runs."""

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

from spsim.deck.load import deck_from_document, tomllib

ROOT = Path(__file__).resolve().parents[1]
QUICK_START = [
    "pip install -e . && spsim run configs/sod.toml",
    'pip install -e ".[test]" && python -m pytest -q',
]


def deck_reference():
    """scripts/deck_reference.py as a module."""
    spec = importlib.util.spec_from_file_location(
        "deck_reference", ROOT / "scripts" / "deck_reference.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_decks_md_is_what_the_models_say():
    written = (ROOT / "docs" / "decks.md").read_text(encoding="utf-8")
    assert written == deck_reference().render(), (
        "docs/decks.md is out of step with spsim/deck/models.py: "
        "run python scripts/deck_reference.py"
    )


def test_the_decks_md_example_is_a_valid_deck():
    text = (ROOT / "docs" / "decks.md").read_text(encoding="utf-8")
    example = re.search(r"```toml\n(.*?)```", text, re.S)[1]
    deck = deck_from_document(tomllib.loads(example), Path("example.toml"))
    assert deck.run.title == "Paper test 2: steady shock"


def test_readme_is_short_and_keeps_the_quick_start():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 250
    top = "\n".join(lines[:30])
    assert all(command in top for command in QUICK_START)
    text = "\n".join(lines)
    for link in ("docs/decks.md", "docs/python.md"):
        assert f"]({link})" in text and (ROOT / link).is_file()


def test_docs_refer_only_to_what_a_clone_has():
    for path in [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]:
        text = path.read_text(encoding="utf-8")
        assert "../shared" not in text and "/work/" not in text, path
        for target in re.findall(r"\]\(([^)#]+)\)", text):
            if not target.startswith(("http://", "https://")):
                assert (path.parent / target).exists(), f"{path.name} links to {target}"


def test_the_python_md_parameter_study_runs(tmp_path):
    text = (ROOT / "docs" / "python.md").read_text(encoding="utf-8")
    code = re.search(r"```python\n(.*?)```", text, re.S)[1]
    assert len(code.strip().splitlines()) <= 15
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    (tmp_path / "study.py").write_text(code)
    run = subprocess.run([sys.executable, "study.py"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600)  # fmt: skip
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert [line.split()[0] for line in lines] == ["50", "100", "200"]
    shocks = [float(re.search(r"shock at x = ([0-9.]+)", line)[1]) for line in lines]
    assert abs(shocks[-1] - 0.8504) < abs(shocks[0] - 0.8504) < 0.03

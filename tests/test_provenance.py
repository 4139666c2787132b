"""run.json's provenance: the commit of the checkout hrlfd runs from, and nothing where it is not a checkout."""

import subprocess
from pathlib import Path

import pytest

import hrlfd
from hrlfd.run import provenance


def git(root: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, check=True).stdout


@pytest.fixture
def repo(tmp_path) -> Path:
    """A git repository laid out as hrlfd's checkout, one commit."""
    (tmp_path / "src" / "hrlfd").mkdir(parents=True)
    (tmp_path / "src" / "hrlfd" / "__init__.py").write_text("")
    (tmp_path / "pyproject.toml").write_text("[project]\nname = 'x'\n")
    git(tmp_path, "init", "-q")
    git(tmp_path, "add", "-A")
    git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "one")
    return tmp_path


def test_a_checkout_names_its_commit_and_whether_tracked_files_changed(repo, monkeypatch):
    monkeypatch.setattr(hrlfd, "__file__", str(repo / "src" / "hrlfd" / "__init__.py"))
    assert provenance.source_checkout() == repo.resolve()
    code = provenance.code_version()
    assert code["git_commit"] == git(repo, "rev-parse", "HEAD").strip() and code["git_dirty"] is False
    (repo / "untracked.txt").write_text("not tracked")
    assert provenance.code_version()["git_dirty"] is False
    (repo / "pyproject.toml").write_text("[project]\nname = 'y'\n")
    assert provenance.code_version()["git_dirty"] is True


def test_an_installed_package_inside_another_repository_names_no_commit(repo, monkeypatch):
    site = repo / ".venv" / "lib" / "python3" / "site-packages" / "hrlfd"
    site.mkdir(parents=True)
    monkeypatch.setattr(hrlfd, "__file__", str(site / "__init__.py"))
    assert provenance.source_checkout() is None
    code = provenance.code_version()
    assert code["git_commit"] is None and code["git_dirty"] is None and code["hrlfd"] == hrlfd.__version__


def test_without_git_no_commit_is_named(repo, monkeypatch):
    monkeypatch.setattr(hrlfd, "__file__", str(repo / "src" / "hrlfd" / "__init__.py"))
    monkeypatch.setenv("PATH", "/nonexistent")
    assert provenance.source_checkout() is None and provenance.code_version()["git_commit"] is None


def test_a_life_record_says_when_and_whether_it_resumed():
    life = provenance.life_record(resumed=True)
    assert life["resumed"] is True and life["started"].endswith("Z") and len(life["started"]) == 20


def test_the_code_summary_names_one_version_or_warns_of_several(tmp_path):
    import json

    def run(name: str, lives) -> tuple[str, Path]:
        (tmp_path / name).mkdir()
        (tmp_path / name / "run.json").write_text(json.dumps({"wandb_id": "x", "lives": lives}))
        return name, tmp_path / name

    same = [run(n, [{"git_commit": "c" * 40, "git_dirty": False}]) for n in ("a", "b")]
    line, by_code = provenance.code_summary(same)
    assert line == "Code: every run on cccccccccc (2 runs)." and by_code == {"cccccccccc": ["a", "b"]}
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "run.json").write_text("{not json")
    assert provenance.recorded_code(broken) == ["unrecorded"]
    assert provenance.code_summary([]) == ("Code: no runs yet.", {})
    line, _ = provenance.code_summary([*same, ("broken", broken)])
    assert line.startswith("Code: the runs are on 2 versions, compare with care")

"""What the package index shows: README links that work there, one version, the license."""

from __future__ import annotations

import re
from pathlib import Path

import tomllib
import yaml

import sb3_hfql

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_readme_links_are_absolute_and_point_at_the_repository():
    repository = PYPROJECT["project"]["urls"]["Repository"]
    text = (ROOT / "README.md").read_text()
    targets = re.findall(r"\]\(([^)\s]+)\)", text)
    assert targets, "the README has links"
    relative = [t for t in targets if not t.startswith(("http://", "https://", "#"))]
    assert relative == [], f"relative links break on the package index: {relative}"
    ours = [t for t in targets if "sb3-hfql/sb3-hfql" in t]
    raw = repository.replace("https://github.com/", "https://raw.githubusercontent.com/")
    assert all(t.startswith((repository, raw)) for t in ours), ours


def test_one_version_source():
    assert PYPROJECT["project"]["dynamic"] == ["version"]
    assert PYPROJECT["tool"]["setuptools"]["dynamic"]["version"]["attr"] == "sb3_hfql.version.__version__"
    assert re.fullmatch(r"\d+\.\d+\.\d+", sb3_hfql.__version__)
    assert f"## {sb3_hfql.__version__}" in (ROOT / "CHANGELOG.md").read_text()


def test_license_file_matches_the_metadata():
    assert PYPROJECT["project"]["license"] == "MIT"
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    assert (ROOT / "sb3_hfql" / "py.typed").is_file()


def test_readme_links_into_the_repository_name_files_that_exist():
    text = (ROOT / "README.md").read_text()
    prefixes = (
        "https://github.com/sb3-hfql/sb3-hfql/blob/main/",
        "https://github.com/sb3-hfql/sb3-hfql/tree/main/",
        "https://raw.githubusercontent.com/sb3-hfql/sb3-hfql/main/",
    )
    paths = [
        target[len(prefix) :].split("#")[0]
        for target in re.findall(r"\]\(([^)\s]+)\)", text)
        for prefix in prefixes
        if target.startswith(prefix)
    ]
    assert paths
    missing = [path for path in paths if not (ROOT / path).exists()]
    assert missing == [], f"README links to files that are not in the repository: {missing}"


def test_citation_names_the_package_version_and_the_paper():
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert citation["version"] == sb3_hfql.__version__
    assert citation["preferred-citation"]["title"].startswith(
        "Learning Hierarchical Fuzzy Rule-based Systems"
    )


def test_moved_modules_import_from_their_old_paths_with_a_warning():
    import importlib
    import sys
    import warnings

    from sb3_hfql.files import export
    from sb3_hfql.learning import kernels

    for old, new in [("sb3_hfql.serialization", export), ("sb3_hfql.kernels", kernels)]:
        sys.modules.pop(old, None)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            module = importlib.import_module(old)
        assert module is new
        assert any(
            issubclass(w.category, DeprecationWarning) and new.__name__ in str(w.message) for w in caught
        )

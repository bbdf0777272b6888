"""The licence and the citation file say the same thing as the package's metadata."""

from __future__ import annotations

from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]


def test_the_licence_is_mit_everywhere():
    text = (REPO / "LICENSE").read_text()
    assert text.startswith("MIT License\n") and "Copyright (c) 2026 the viden authors" in text
    pyproject = (REPO / "pyproject.toml").read_text().splitlines()  # text: tomllib is not in Python 3.10
    assert 'license = "MIT"' in pyproject and 'license-files = ["LICENSE"]' in pyproject
    assert yaml.safe_load((REPO / "CITATION.cff").read_text())["license"] == "MIT"


def test_the_citation_file_names_the_software_and_prefers_the_paper():
    import viden

    cff = yaml.safe_load((REPO / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert cff["version"] == viden.__version__ and cff["authors"] == [{"name": "the viden authors"}]
    paper = cff["preferred-citation"]
    assert paper["title"] == "Embodiment-Agnostic Navigation Policy Trained with Visual Demonstrations"
    assert [(a["given-names"], a["family-names"]) for a in paper["authors"]] == [
        ("Nimrod", "Curtis"),
        ("Osher", "Azulay"),
        ("Avishai", "Sintov"),
    ]
    assert paper["year"] == 2024 and paper["url"] == "https://arxiv.org/abs/2412.20226"

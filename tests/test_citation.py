"""The licence and the citation file say the same thing as the package's metadata."""

from __future__ import annotations

from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]


def test_the_licence_is_apache_2_everywhere():
    text = (REPO / "LICENSE").read_text()
    assert text.lstrip().startswith("Apache License")
    assert "Version 2.0, January 2004" in text and "Copyright 2026 the viden authors" in text
    pyproject = (REPO / "pyproject.toml").read_text().splitlines()  # text: tomllib is not in Python 3.10
    assert 'license = "Apache-2.0"' in pyproject and 'license-files = ["LICENSE"]' in pyproject
    assert yaml.safe_load((REPO / "CITATION.cff").read_text())["license"] == "Apache-2.0"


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

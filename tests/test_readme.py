"""The README's interface tables are the model descriptions' (scripts/interface_table.py)."""

import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))

from interface_table import table  # noqa: E402


@pytest.mark.parametrize("model", ["CompliantMechanism", "FeedbackLinearizingController"])
def test_readme_interface_table_matches_the_model_description(model):
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert table(model) in readme, (
        f"README's {model} table is stale: regenerate it with "
        f"`.venv/bin/python scripts/interface_table.py {model}`"
    )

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


def python_blocks(readme: str) -> list[str]:
    blocks, inside, lines = [], False, []
    for line in readme.splitlines():
        if line.strip() == "```python":
            inside, lines = True, []
        elif inside and line.strip() == "```":
            inside = False
            blocks.append("\n".join(lines))
        elif inside:
            lines.append(line)
    return blocks


def test_readme_master_in_the_standard_order_runs_and_tracks(tmp_path, monkeypatch, capsys):
    """The README's twenty-line master (FMI 2.0's order) runs as written and ends on the
    reference."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = next(b for b in python_blocks(readme) if "FMU2Slave" in b and "doStep" in b)
    monkeypatch.chdir(ROOT)
    exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out
    err = float(out.split("theta_ref - theta at the end: ")[1].split()[0])
    assert abs(err) < 1e-5, out

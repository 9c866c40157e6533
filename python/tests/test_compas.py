"""COMPAS's own reader on what the CLI writes: boxes drawn with COMPAS keep their guid and name
through `mason stability --compas-out` and `mason plan convert --compas`. COMPAS is not installed
in CI, so these tests skip there; run them with

    pip install compas && cargo build -p mason-cli && pytest python/tests/test_compas.py
"""

import subprocess
from pathlib import Path

import pytest

compas = pytest.importorskip("compas")
from compas.geometry import Box, Frame

MASON = Path(__file__).resolve().parents[2] / "target" / "debug" / "mason"


@pytest.mark.skipif(not MASON.exists(), reason="needs the CLI: cargo build -p mason-cli")
def test_compas_reads_back_the_settled_and_converted_boxes_with_their_identity(tmp_path):
    boxes = []
    for i in range(2):
        box = Box(0.3, 0.2, 0.1, frame=Frame([0.8, -0.152 + 0.304 * i, 0.05], [1, 0, 0], [0, 1, 0]))
        box.name = f"north-{i}"
        boxes.append(box)
    drawn = tmp_path / "boxes.json"
    compas.json_dump(boxes, str(drawn))
    for args, out in [
        (["stability", str(drawn), "--compas-out"], tmp_path / "settled.json"),
        (["plan", "convert", str(drawn), "--compas", "-o"], tmp_path / "converted.json"),
    ]:
        subprocess.run([str(MASON), *args, str(out)], check=True, capture_output=True)
        back = compas.json_load(str(out))
        assert [type(b) for b in back] == [Box, Box]
        assert [str(b.guid) for b in back] == [str(b.guid) for b in boxes], out
        assert [b.name for b in back] == ["north-0", "north-1"], out
        assert all(abs(b.xsize - 0.3) < 1e-9 and abs(b.zsize - 0.1) < 1e-9 for b in back), out

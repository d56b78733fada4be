"""Out-of-range numbers: one line naming the input and the valid range, never a traceback (issue 30, item 18)."""
from __future__ import annotations

import json

import pytest

from bipcad import BipcadError, shapes
from bipcad.io.offsets import apply_offsets, parse_turns, read_offsets


@pytest.mark.parametrize("text, message", [
    ('{"offsets": [[1' + "0" * 400 + ', 0, 0]]}', r"offset 0 is .*within \+-1e\+100"),
    ('{"offsets": [[1e300, 0, 0]]}', r"offset 0 is \[1e\+300, 0, 0\].*within \+-1e\+100"),
    ("[" * 100_000 + "]" * 100_000, r"nested too deeply"),
])
def test_offsets_out_of_range_are_one_line(tmp_path, text, message):
    path = tmp_path / "offsets.json"
    path.write_text(text)
    with pytest.raises(BipcadError, match=message):
        read_offsets(path, 1)


@pytest.mark.parametrize("scale", [1e-120, 1e200, 10 ** 400])
def test_a_turn_scale_out_of_range_is_refused(scale):
    with pytest.raises(BipcadError, match=r"turn 0 .*scale.*\[1e-30, 1e\+30\]"):
        parse_turns({"turns": [{"rotation": [0, 0, 0], "scale": scale}]}, 1)


def test_an_offset_beyond_float_precision_of_the_control_is_refused():
    box = shapes.box((1, 1, 1))
    with pytest.raises(BipcadError, match=r"offset 0 .*size 1 .*1e\+17.*within 1e\+12 times"):
        apply_offsets([box], [[1e17, 0, 0]])
    moved = apply_offsets([box], [[1e6, 0, 0]])[0]
    assert abs(moved.volume - 1.0) < 1e-6


def test_a_model_offsets_file_with_a_huge_integer_is_one_line(tmp_path):
    path = tmp_path / "o.json"
    path.write_text(json.dumps({"bipcad": "offsets", "version": 1, "offsets": [[10 ** 400, 0, 0]]}))
    with pytest.raises(BipcadError, match=str(path)):
        read_offsets(path, 1)


@pytest.mark.parametrize("basis", ["bezier", "bspline"])
def test_a_t_just_past_one_is_printed_as_it_is(basis):
    """``t = 1.0000000000000002`` was reported as ``t = 1 is outside [0, 1]`` (issue 30, item 20)."""
    from bipcad.core.bases import resolve_basis

    b = resolve_basis(basis, None, None)
    with pytest.raises(BipcadError, match=r"t = 1\.0000000000000002 is outside"):
        b.weights([0.5, 1.0000000000000002], 4)

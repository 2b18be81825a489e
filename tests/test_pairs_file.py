"""Pairs files (evaluate --pairs): what Excel and hand-editing produce, and the line numbers of errors."""
import pytest

from handreach.config import Config
from handreach.errors import HandreachError
from handreach.analysis.evaluation import read_pairs

HEADER = "hand_x,hand_y,target_x,target_y"
ROW = "0.1,0.1,0.2,0.2"


def _read(tmp_path, data):
    path = tmp_path / "pairs.csv"
    path.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
    return read_pairs(path, Config())


def _refused(tmp_path, data, *words):
    with pytest.raises(HandreachError) as info:
        _read(tmp_path, data)
    message = str(info.value)
    assert "\n" not in message and "pairs.csv" in message
    for w in words:
        assert w in message, message
    return message


def test_a_utf8_bom_is_accepted(tmp_path):
    pairs = _read(tmp_path, b"\xef\xbb\xbf" + f"{HEADER}\r\n{ROW}\r\n".encode())
    assert pairs.tolist() == [[0.1, 0.1, 0.2, 0.2]]


def test_columns_in_any_order_and_extra_columns_are_read_by_name(tmp_path):
    pairs = _read(tmp_path, "note,target_y,target_x,hand_y,hand_x\nA,0.25,0.2,0.12,0.1\n")
    assert pairs.tolist() == [[0.1, 0.12, 0.2, 0.25]]


def test_a_duplicate_column_is_refused(tmp_path):
    _refused(tmp_path, f"{HEADER},hand_x\n{ROW},0.3\n", "duplicate column", "hand_x", "line 1")


@pytest.mark.parametrize("row, cells", [(ROW + ",0.3", "5 cells"), ("0.1,0.1,0.2", "3 cells")])
def test_a_row_with_an_extra_or_a_missing_cell_is_refused(tmp_path, row, cells):
    _refused(tmp_path, f"{HEADER}\n{ROW}\n{row}\n", "line 3", cells, "header has 4")


def test_blank_lines_are_skipped_and_errors_name_the_physical_line(tmp_path):
    assert _read(tmp_path, f"\n{HEADER}\n\n{ROW}\n   \n\n{ROW}\n\n").shape == (2, 4)
    _refused(tmp_path, f"{HEADER}\n\n\n{ROW}\n\n0.1,x,0.2,0.2\n", "line 6", "hand_y", "not a number")
    # A quoted cell that spans two lines: the row's line is the one where it ends.
    _refused(tmp_path, f'{HEADER}\n{ROW}\n0.1,"0.1\n",0.2,zz\n', "line 4", "target_y")


def test_the_target_must_lie_in_the_visual_field(tmp_path):
    assert _read(tmp_path, f"{HEADER}\n0.1,0.1,0.3,0.0\n").tolist() == [[0.1, 0.1, 0.3, 0.0]]   # its edges count
    _refused(tmp_path, f"{HEADER}\n0.1,0.1,0.3001,0.1\n", "line 2", "outside the visual field", "0.0..0.3")
    _refused(tmp_path, f"{HEADER}\n0.1,0.1,0.1,-0.01\n", "line 2", "outside the visual field")


def test_an_empty_file_and_a_header_only_file(tmp_path):
    _refused(tmp_path, "", "empty", HEADER)
    _refused(tmp_path, "\n\n", "empty")
    _refused(tmp_path, f"{HEADER}\n\n", "no pairs")


def test_non_utf8_bytes_are_refused(tmp_path):
    _refused(tmp_path, f"{HEADER}\n0.1,0.1,0.2,0.2\xe9\n".encode("latin-1"), "cannot read")

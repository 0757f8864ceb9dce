"""The workbook runner finds the numbered notebooks and refuses an empty folder."""

import pytest

from ehatools.workbook import NOTEBOOKS, find_notebooks


def test_finds_the_five_numbered_notebooks_in_order():
    names = [p.name[:2] for p in find_notebooks(NOTEBOOKS)]
    assert names == ["01", "02", "03", "04", "05"]


def test_empty_folder_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="no numbered notebooks"):
        find_notebooks(tmp_path)

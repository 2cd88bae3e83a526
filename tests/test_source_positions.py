"""Where a kernel's compile error points (taichi_dem.core.source_positions): at the file, line,
function and node, both with this package's cheap positions and with Taichi's own (which a
user's kernels keep)."""
import inspect
import os

import pytest
import taichi as ti

from taichi_dem.core import source_positions


def misspelt_kernel():
    @ti.kernel
    def misspelt() -> ti.i32:
        total = 0
        total += undefined_name  # noqa: F821
        return total
    return misspelt


def compile_error() -> str:
    with pytest.raises(ti.TaichiNameError) as error:
        misspelt_kernel()()
    return str(error.value)


def bad_line():
    lines, first = inspect.getsourcelines(misspelt_kernel)
    offset = next(k for k, line in enumerate(lines) if "undefined_name" in line)
    return first + offset, lines[offset].rstrip()


def carets_under(message: str, source_line: str) -> str:
    """The columns the caret line under ``source_line`` marks, as the text above them."""
    lines = message.splitlines()
    at = lines.index(source_line)
    marks = lines[at + 1]
    return source_line[marks.index("^"):marks.rindex("^") + 1]


@pytest.mark.parametrize("cheap", [False, True], ids=["taichis", "cheap"])
def test_a_compile_error_names_file_line_function_and_node(monkeypatch, cheap):
    if cheap:       # this file's functions placed as the package's own are
        here = os.path.dirname(os.path.abspath(__file__)) + os.sep
        monkeypatch.setattr(source_positions, "ours_under", source_positions.ours_under + (here,))
    message = compile_error()
    line, source = bad_line()
    assert f'File "{os.path.abspath(__file__)}", line {line}, in misspelt:' in message
    assert carets_under(message, source) == "undefined_name"
    assert 'Name "undefined_name" is not defined' in message


def test_the_package_and_taichi_are_placed_cheaply_and_a_users_file_is_not():
    import taichi
    import taichi_dem
    cheap = source_positions.ours_under
    assert os.path.dirname(os.path.abspath(taichi_dem.__file__)) + os.sep in cheap
    assert os.path.dirname(os.path.abspath(taichi.__file__)) + os.sep in cheap
    assert not os.path.abspath(__file__).startswith(cheap)

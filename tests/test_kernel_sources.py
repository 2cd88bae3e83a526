"""What Taichi's front end reads of a kernel's source (taichi_dem.core.kernel_sources): a compile
error points at the file, line, function and node, both with this package's cheap positions and
with Taichi's own (which a user's kernels keep); a package function's source is read once."""
import inspect
import os

import pytest
import taichi as ti

from taichi_dem.core import kernel_sources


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
        monkeypatch.setattr(kernel_sources, "ours_under", kernel_sources.ours_under + (here,))
    message = compile_error()
    line, source = bad_line()
    assert f'File "{os.path.abspath(__file__)}", line {line}, in misspelt:' in message
    assert carets_under(message, source) == "undefined_name"
    assert 'Name "undefined_name" is not defined' in message


def test_the_package_and_taichi_are_placed_cheaply_and_a_users_file_is_not():
    import taichi
    import taichi_dem
    cheap = kernel_sources.ours_under
    assert os.path.dirname(os.path.abspath(taichi_dem.__file__)) + os.sep in cheap
    assert os.path.dirname(os.path.abspath(taichi.__file__)) + os.sep in cheap
    assert not os.path.abspath(__file__).startswith(cheap)


def test_a_package_functions_source_is_read_once_and_a_users_each_time(monkeypatch):
    import inspect as inspect_module
    from taichi.lang import kernel_impl
    reads = []
    taichis = inspect_module.getsourcelines

    def counted(obj):
        reads.append(obj)
        return taichis(obj)
    monkeypatch.setattr(inspect_module, "getsourcelines", counted)
    package_function = kernel_sources.position
    first = kernel_impl.getsourcelines(package_function)
    again = kernel_impl.getsourcelines(package_function)
    assert again == first == taichis(package_function)
    assert reads.count(package_function) <= 1
    for _ in range(2):
        assert kernel_impl.getsourcelines(misspelt_kernel) == taichis(misspelt_kernel)
    assert reads.count(misspelt_kernel) == 2

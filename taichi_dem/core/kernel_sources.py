"""Two costs of Taichi's Python front end, cut for the kernels of this package.

Each time Taichi (1.7) turns a kernel into its IR, which it does for every new simulation
(its fields are template arguments) from a cold kernel cache or a warm one, it

* reads the source lines of every function the kernel calls, once per call site
  (``inspect.getsourcelines``: 0.2 s of the default drum's build);
* formats a source position for every statement and expression: the file, the line, and
  the line with a row of carets under the node, both wrapped to 80 columns by ``textwrap``
  (0.5 s). The positions are kept for error messages only (a compile error, a failed
  ``assert`` in debug mode).

For the functions whose source lies in this package or in Taichi's (its vector and matrix
operations, which this package's kernels call), :func:`install` keeps each function's source
lines once read, and gives each node its position without the wrapping (:func:`position`:
the source line as it stands and the carets under the node; the first line of a node that
spans several). Functions from any other file (a user's own, which may be edited and run
again in one session) keep Taichi's own reading and positions. What the kernels compute
depends on neither: only the text of error messages (and of the checks that debug mode
compiles in) reads the positions.
"""
import os

_PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) + os.sep

#: the folders whose functions these shortcuts serve (set by :func:`install`)
ours_under = ()

_source_lines = {}      # a function's code object: its (source lines, first line number)


def _taichis_own() -> str:
    import taichi
    return os.path.dirname(os.path.abspath(taichi.__file__)) + os.sep


def _ours(file) -> bool:
    return isinstance(file, str) and os.path.abspath(file).startswith(ours_under)


def position(file: str, line: int, function: str, source_line: str, first: int, end: int | None) -> str:
    """Where a node is, as Taichi's messages say it: ``File "...", line N, in f:``, then the
    source line and carets under columns ``first`` to ``end`` (None: to the line's end)."""
    code = source_line.rstrip()
    stop = len(code) if end is None else end
    return (f'File "{file}", line {line}, in {function}:\n'
            f"{code}\n{' ' * first}{'^' * max(stop - first, 1)}\n")


def install():
    """Put both shortcuts in Taichi's front end (once). A Taichi whose front end lacks what
    they replace is left alone, and a node they cannot place gets Taichi's own position."""
    try:
        from taichi.lang import kernel_impl
        from taichi.lang.ast import ast_transformer_utils
        context = ast_transformer_utils.ASTTransformerContext
        taichis_position = context.get_pos_info
        taichis_lines = kernel_impl.getsourcelines
    except (ImportError, AttributeError):
        return
    if getattr(taichis_position, "taichi_dem", False):
        return
    global ours_under
    ours_under = (_PACKAGE, _taichis_own())

    def getsourcelines(func):
        code = getattr(func, "__code__", None)
        if code is None or not _ours(code.co_filename):
            return taichis_lines(func)
        lines = _source_lines.get(code)
        if lines is None:
            lines = _source_lines[code] = taichis_lines(func)
        return list(lines[0]), lines[1]

    def get_pos_info(self, node):
        try:
            ours = getattr(self, "_taichi_dem_ours", None)
            if ours is None:         # one context per function compiled
                ours = self._taichi_dem_ours = _ours(self.file)
            if ours:
                same_line = node.lineno == node.end_lineno
                return position(self.file, node.lineno + self.lineno_offset, self.func.func.__name__,
                                self.src[node.lineno - 1], self.indent + node.col_offset,
                                self.indent + node.end_col_offset if same_line else None)
        except (AttributeError, IndexError, TypeError):
            pass
        return taichis_position(self, node)

    get_pos_info.taichi_dem = True
    kernel_impl.getsourcelines = getsourcelines
    context.get_pos_info = get_pos_info

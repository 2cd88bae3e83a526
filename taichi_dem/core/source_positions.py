"""Cheaper source positions for this package's kernels while Taichi compiles them.

As Taichi (1.7) turns a kernel into its IR, it formats a source position for every
statement and expression: the file, the line, and the line with a row of carets under the
node, both wrapped to 80 columns by ``textwrap``. The positions are kept for error messages
only (a compile error, a failed ``assert`` in debug mode), but the wrapping is paid for
every node of every kernel of every new simulation, built from a cold kernel cache or a warm
one. For the functions of this package and Taichi's own (its vector and matrix operations, which
this package's kernels call), :func:`install` gives each node the same position without the
wrapping (the source line as it stands and the carets under the node, the first line of a
node that spans several). Functions from any other file (a user's own) keep Taichi's
positions. Nothing the compiler generates depends on these strings.
"""
import os

_PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) + os.sep


#: the folders whose functions get :func:`position` (set by :func:`install`)
ours_under = ()


def _taichis_own() -> str:
    import taichi
    return os.path.dirname(os.path.abspath(taichi.__file__)) + os.sep


def position(file: str, line: int, function: str, source_line: str, first: int, end: int | None) -> str:
    """Where a node is, as Taichi's messages say it: ``File "...", line N, in f:``, then the
    source line and carets under columns ``first`` to ``end`` (None: to the line's end)."""
    code = source_line.rstrip()
    stop = len(code) if end is None else end
    return (f'File "{file}", line {line}, in {function}:\n'
            f"{code}\n{' ' * first}{'^' * max(stop - first, 1)}\n")


def install():
    """Use :func:`position` for the functions whose source is in this package or in Taichi's
    (once; a Taichi whose front end has no ``get_pos_info`` is left alone, and any node this
    cannot place gets Taichi's own position)."""
    try:
        from taichi.lang.ast import ast_transformer_utils
        context = ast_transformer_utils.ASTTransformerContext
        taichis = context.get_pos_info
    except (ImportError, AttributeError):
        return
    if getattr(taichis, "taichi_dem_positions", False):
        return
    global ours_under
    ours_under = (_PACKAGE, _taichis_own())

    def get_pos_info(self, node):
        try:
            ours = getattr(self, "_taichi_dem_ours", None)
            if ours is None:         # one context per function compiled
                ours = self._taichi_dem_ours = os.path.abspath(self.file).startswith(ours_under)
            if ours:
                same_line = node.lineno == node.end_lineno
                return position(self.file, node.lineno + self.lineno_offset, self.func.func.__name__,
                                self.src[node.lineno - 1], self.indent + node.col_offset,
                                self.indent + node.end_col_offset if same_line else None)
        except (AttributeError, IndexError, TypeError):
            pass
        return taichis(self, node)

    get_pos_info.taichi_dem_positions = True
    get_pos_info.taichis = taichis
    context.get_pos_info = get_pos_info

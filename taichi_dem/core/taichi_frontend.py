"""Two costs of Taichi 1.7's Python front end, removed: the same kernels, built faster.

Every time Taichi turns a kernel (or one call of a ``ti.func`` inlined into it) into its
IR, its Python front end

* reads the function's source again (``inspect.getsourcelines``, which tokenizes the whole
  module's text), at every call site of every ``ti.func``: 257 times for the default drum's
  kernels;
* formats, for every syntax node it visits, a source excerpt with a caret line under the
  node, wrapped by ``textwrap`` (15 670 times for the default drum), to attach to the
  node's statements as debug information: the text Taichi prints if the node fails to
  compile, or an assertion in debug mode fails.

Together they took about half a second of building the default drum and taking its first
step, with the kernel cache empty or warm (docs/performance.md). Here each function's source
is read once per process (it cannot change while the process runs: Python has compiled it),
and the excerpt is the node's first source line with its caret, unwrapped. The IR, and so the
compiled kernels, their offline-cache keys and their bits, are the same: neither text is
part of the IR Taichi compiles or of its cache key.

:func:`install` applies this to the Taichi versions it was checked against (1.7.x) and
leaves any other version as it is; ``TAICHI_DEM_TAICHI_FRONTEND=0`` leaves Taichi as it is.
"""
from __future__ import annotations

import ast
import os
import textwrap
import weakref

import taichi as ti

CHECKED = ((1, 7),)          # Taichi (major, minor) versions whose front end this matches
_installed = False
_sources: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()   # function -> its source, read once


def applies() -> bool:
    """Whether :func:`install` changes this Taichi (a checked version, and not turned off)."""
    if os.environ.get("TAICHI_DEM_TAICHI_FRONTEND") == "0":
        return False
    return tuple(ti.__version__[:2]) in CHECKED


def install() -> bool:
    """Apply both changes once (see the module's text); whether they are in place."""
    global _installed
    if _installed or not applies():
        return _installed
    from taichi.lang import kernel_impl
    from taichi.lang.ast import ast_transformer_utils
    original = getattr(kernel_impl, "_get_tree_and_ctx", None)
    context = getattr(ast_transformer_utils, "ASTTransformerContext", None)
    if original is None or context is None or not hasattr(context, "get_pos_info"):
        return False
    kernel_impl._get_tree_and_ctx = _tree_and_context(kernel_impl, context)
    context.get_pos_info = _position
    _installed = True
    return True


def _source(func):
    """``(file, lines, first line number, dedented text)`` of ``func``, read once."""
    entry = _sources.get(func)
    if entry is None:
        from taichi.lang._wrap_inspect import getsourcefile, getsourcelines
        file = getsourcefile(func)
        lines, start = getsourcelines(func)
        lines = [textwrap.fill(line, tabsize=4, width=9999) for line in lines]
        entry = (file, tuple(lines), start, textwrap.dedent("\n".join(lines)))
        _sources[func] = entry
    return entry


def _tree_and_context(kernel_impl, context_type):
    """Taichi 1.7's ``kernel_impl._get_tree_and_ctx``, with the source read once per function."""

    def get_tree_and_ctx(self, excluded_parameters=(), is_kernel=True, arg_features=None, args=None,
                         ast_builder=None, is_real_function=False):
        file, lines, start_lineno, text = _source(self.func)
        tree = ast.parse(text)          # a new tree each time: the transformer annotates its nodes
        tree.body[0].decorator_list = []
        global_vars = kernel_impl._get_global_vars(self.func)
        if is_kernel or is_real_function:
            # inject template parameters into globals
            for i in self.template_slot_locations:
                global_vars[self.arguments[i].name] = args[i]
        return tree, context_type(
            excluded_parameters=excluded_parameters, is_kernel=is_kernel, func=self, arg_features=arg_features,
            global_vars=global_vars, argument_data=args, src=list(lines), start_lineno=start_lineno, file=file,
            ast_builder=ast_builder, is_real_function=is_real_function)

    return get_tree_and_ctx


def _position(self, node) -> str:
    """Where ``node`` is: its file, line and function, then its first source line with a caret
    under the node (Taichi's own text, less the wrapping of long lines and the other lines of
    a node that spans several)."""
    line = self.src[node.lineno - 1]
    start = self.indent + node.col_offset
    end = self.indent + node.end_col_offset if node.end_lineno == node.lineno else len(line.rstrip())
    return (f'File "{self.file}", line {node.lineno + self.lineno_offset}, in {self.func.func.__name__}:\n'
            f"{line}\n{' ' * start}{'^' * max(end - start, 1)}\n")

"""Python 3.8 support for the base install (the robot runtime).

The code is written for Python >= 3.10 with `from __future__ import annotations`, so PEP 604
(`X | None`) and PEP 585 (`list[X]`) annotations are strings that 3.8 cannot evaluate. Python
itself never evaluates them; typer (the CLI) and `hexpipe.config.from_dict` do. `type_hints`
evaluates such strings on any Python by rewriting them into `typing.Union` / `typing.List`
first; `fix_annotations` does it in place for a function, so typer sees ready-made types.
On Python >= 3.10 both are plain `typing.get_type_hints`.
"""

from __future__ import annotations

import ast
import sys
import typing

NEEDS_REWRITE = sys.version_info < (3, 10)

_GENERICS = {"list": "List", "dict": "Dict", "tuple": "Tuple", "set": "Set",
             "frozenset": "FrozenSet", "type": "Type"}


class _Rewrite(ast.NodeTransformer):
    """`A | B` -> `__typing.Union[A, B]`; `list[X]` -> `__typing.List[X]`."""

    def visit_BinOp(self, node: ast.BinOp) -> ast.AST:
        self.generic_visit(node)
        if not isinstance(node.op, ast.BitOr):
            return node
        members = []
        for side in (node.left, node.right):
            if (isinstance(side, ast.Subscript) and isinstance(side.value, ast.Attribute)
                    and side.value.attr == "Union" and getattr(side, "_hexpipe_union", False)):
                inner = side.slice.value if isinstance(side.slice, ast.Index) else side.slice
                members.extend(inner.elts if isinstance(inner, ast.Tuple) else [inner])
            else:
                members.append(side)
        tup = ast.Tuple(elts=members, ctx=ast.Load())
        sub = ast.Subscript(value=_typing_attr("Union"), slice=_index(tup), ctx=ast.Load())
        sub._hexpipe_union = True
        return ast.copy_location(sub, node)

    def visit_Subscript(self, node: ast.Subscript) -> ast.AST:
        self.generic_visit(node)
        if isinstance(node.value, ast.Name) and node.value.id in _GENERICS:
            node.value = _typing_attr(_GENERICS[node.value.id])
        return node


def _typing_attr(name: str) -> ast.Attribute:
    return ast.Attribute(value=ast.Name(id="__typing", ctx=ast.Load()), attr=name,
                         ctx=ast.Load())


def _index(node: ast.expr) -> ast.expr:
    return ast.Index(value=node) if sys.version_info < (3, 9) else node  # noqa: UP036


def evaluate(annotation: str, globalns: dict, localns: dict | None = None) -> typing.Any:
    """The type an annotation string names, PEP 604/585 syntax included, on any Python."""
    tree = ast.fix_missing_locations(_Rewrite().visit(ast.parse(annotation, mode="eval")))
    namespace = dict(globalns)
    namespace.update(localns or {})
    namespace["__typing"] = typing
    return eval(compile(tree, "<annotation>", "eval"), namespace)  # noqa: S307 - own source


def type_hints(obj: typing.Any) -> dict:
    """`typing.get_type_hints(obj)` that also works on 3.8/3.9 with 3.10 syntax."""
    if not NEEDS_REWRITE:
        return typing.get_type_hints(obj)
    hints: dict = {}
    classes = reversed(obj.__mro__) if isinstance(obj, type) else [obj]
    for klass in classes:
        module = sys.modules.get(getattr(klass, "__module__", ""), None)
        globalns = dict(vars(module)) if module else {}
        globalns.update(getattr(klass, "__globals__", {}))
        for name, ann in dict(getattr(klass, "__annotations__", {})).items():
            hints[name] = evaluate(ann, globalns) if isinstance(ann, str) else ann
    return hints


def fix_annotations(func: typing.Callable) -> None:
    """Replace `func`'s string annotations by the types they name (for typer on 3.8/3.9)."""
    if not NEEDS_REWRITE:
        return
    target = getattr(func, "__wrapped__", func)
    globalns = getattr(target, "__globals__", {})
    for f in {id(func): func, id(target): target}.values():
        ann = getattr(f, "__annotations__", None)
        if not ann:
            continue
        for name, value in list(ann.items()):
            if isinstance(value, str):
                try:
                    ann[name] = evaluate(value, globalns)
                except Exception:  # noqa: BLE001 - left as it was: only that command suffers
                    continue


def fix_typer_app(app: typing.Any) -> None:
    """`fix_annotations` on every command and callback of a typer app and its sub-apps."""
    if not NEEDS_REWRITE:
        return
    if app.registered_callback is not None and app.registered_callback.callback:
        fix_annotations(app.registered_callback.callback)
    for command in app.registered_commands:
        if command.callback is not None:
            fix_annotations(command.callback)
    for group in app.registered_groups:
        if group.callback is not None:
            fix_annotations(group.callback)
        if group.typer_instance is not None:
            fix_typer_app(group.typer_instance)

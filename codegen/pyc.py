"""A translator from a restricted Python subset to C99, for the supervisor's per-sample classes.

The supervisor's logic is written once, in Python; the compiled supervisor FMU needs it in C
with the same IEEE operations in the same order.  This module reads a class's source
(``inspect.getsource``) and prints it as a C struct (its ``self`` attributes) with one function
per method, so the C is regenerated from the Python whenever that changes.

The subset (anything else raises :class:`Unsupported`, naming the construct and the line):

* a class whose ``__init__(self, p, ...)`` sets attributes from the parameter mapping
  ``p["name"]`` (read as ``p->name`` of the generated ``Params`` struct), numbers, module-level
  float constants and the other arguments; methods on float / int / bool arguments
  (annotations ``float``, ``int``, ``bool``; unannotated = float);
* statements: assignment (also to ``self.attr`` and tuples: all right-hand sides first, as
  Python does), augmented assignment (also to subscripts), ``if/elif/else``, ``for i in
  range(...)``, ``while``, ``return`` of a value or of a tuple (written to ``out[]``), calls,
  and ``try: v = float(e) except ...: v = math.nan`` (kept as the conversion: a C double is
  always a number);
* with an ``instance`` (see :class:`ClassTranslator`): attributes typed from a live object
  (arrays of numbers, nested objects of translated classes, properties), array arguments (an
  array attribute, alias or local array passed on as its pointer), subscripts of
  tuple-returning calls (evaluated before the statement), an array attribute set from a tuple
  display of its length (all values first) or from another array of its length;
* ``externs`` (:class:`Extern`): callables of the object that are generated code elsewhere
  (closures in Python, functions in C), as ``self.f(...)`` in an expression or as
  ``name = self.f(...)`` (a local array of the tuple it returns);
* expressions: float and int arithmetic (``/`` always in double, as Python's true division;
  ``<<`` of ints),
  comparisons (chained ones too), ``and``/``or``/``not`` on conditions, ``a if c else b``,
  ``sum`` of an int/bool array (not of floats: Python 3.12+ sums floats with compensation),
  ``abs``, two-argument ``min``/``max`` (Python's: ``min(a, b) = b if b < a else a``, so NaN
  behaves as in Python, not as ``fmin``), ``float()``/``int()``, ``math.<f>(...)`` (the same
  libm function: ``sin``, ``cos``, ``copysign``, ``sqrt``, ``exp``, ``log``, ``fabs``...),
  ``math.pi`` / ``math.inf`` / ``math.nan``, calls of the class's own methods.

Where C cannot follow Python, the translation assumes the Python never gets there: Python
raises on ``x / 0.0`` (ZeroDivisionError), on ``math.sin(inf)`` and other domain errors
(ValueError) and on ``math.exp`` / ``**`` overflow (OverflowError), where C returns inf or NaN;
Python's ints are unbounded, C's ``int`` has 32 bits (a sample counter at 1 kHz overflows after
24.8 days); a local list holds at most ``LIST_CAPACITY`` items; a ``for`` loop's variable ends
one past the last value in C (Python: the last value), so it must not be read after the loop.

Locals are prefixed ``l_`` (so a local ``sin`` does not hide libm's).  Floats are printed with
``repr`` (the shortest text that reads back as the same double).  Compile with
``-ffp-contract=off`` (no fused multiply-add: Python rounds every operation).  Build time only.
"""
from __future__ import annotations

import ast
import re
import inspect
import math
import textwrap

C_TYPES = {"float": "double", "int": "int", "bool": "int"}
LIST_CAPACITY = 16
"""Most items a local list built by ``append`` may hold."""
MATH_FUNCTIONS = {"sin", "cos", "tan", "atan", "atan2", "asin", "acos", "exp", "log", "log2", "sqrt", "fabs",
                  "copysign", "tanh", "sinh", "cosh", "hypot", "fmod"}
MATH_TO_INT = {"floor", "ceil"}
"""Python's math.floor / math.ceil return an int."""
MATH_PREDICATES = {"isnan": "isnan", "isfinite": "isfinite", "isinf": "isinf"}
MATH_CONSTANTS = {"pi": math.pi, "e": math.e, "tau": math.tau, "inf": math.inf, "nan": math.nan}
_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_CMPOPS = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}


class Unsupported(ValueError):
    """A construct outside the translatable subset."""


def c_float(v: float) -> str:
    """A double literal that reads back as exactly ``v``."""
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    text = repr(float(v))
    return f"({text})" if text.startswith("-") else text


class _Function:
    """Translation state of one method: local variable types, emitted lines."""

    def __init__(self, cls: "ClassTranslator", node: ast.FunctionDef):
        self.cls, self.node = cls, node
        self.locals: dict[str, str] = {}
        self.args: dict[str, str] = {}
        self.lines: list[str] = []
        self.returns_tuple = 0
        self.returns_value: str | None = None
        self.tmp = 0
        self.arrays: dict[str, tuple[str, int]] = {}
        self.local_arrays: dict[str, tuple[str, int]] = {}   # locals set from an extern's tuple
        self.is_property = False
        self.lists: dict[str, str | None] = {}        # local lists built by append: element type
        self.aliases: dict[str, str] = {}             # local names of array attributes
        self.list_returns: list | None = None         # return of a tuple with lists: per element "s"/"l"
        self.pending: list[str] = []
        self.c_name = "init" if node.name == "__init__" else "call" if node.name == "__call__" else node.name

    def fail(self, node, what: str):
        raise Unsupported(f"{self.cls.name}.{self.node.name}, line {getattr(node, 'lineno', '?')}: {what} "
                          f"({ast.unparse(node) if isinstance(node, ast.AST) else node})")

    # ------------------------------------------------------------------ expressions
    def type_of(self, node) -> str:
        """'double', 'int' or 'bool' (int in C) of an expression."""
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool):
                return "bool"
            return "int" if isinstance(node.value, int) else "double"
        if isinstance(node, ast.Name):
            if node.id in self.lists:
                return "bool"
            if node.id in self.locals:
                return self.locals[node.id]
            if node.id in self.args:
                return self.args[node.id]
            if node.id in self.cls.constants:
                return "int" if isinstance(self.cls.constants[node.id], int) else "double"
            return "double"
        if isinstance(node, ast.Attribute):
            if isinstance(node.value, ast.Name) and node.value.id == "self":
                m = self.cls.method(node.attr) if node.attr in self.cls._defs else None
                if m is not None and m.is_property:
                    return m.returns_value or "double"
                f = self.cls.field(node.attr)
                return f if isinstance(f, str) else "double"
            return "double"
        if isinstance(node, ast.BinOp):
            if isinstance(node.op, (ast.Div, ast.Pow)):
                return "double"
            a, b = self.type_of(node.left), self.type_of(node.right)
            return "double" if "double" in (a, b) else "int"
        if isinstance(node, ast.UnaryOp):
            return "bool" if isinstance(node.op, ast.Not) else self.type_of(node.operand)
        if isinstance(node, (ast.Compare, ast.BoolOp)):
            return "bool"
        if isinstance(node, ast.IfExp):
            a, b = self.type_of(node.body), self.type_of(node.orelse)
            return "double" if "double" in (a, b) else a
        if isinstance(node, ast.Subscript):
            ref, t = self.array_ref(node.value)
            return t if ref is not None else "double"
        if isinstance(node, ast.Call):
            f = node.func
            if isinstance(f, ast.Name):
                if f.id == "sum":
                    return self.type_of(ast.Subscript(value=node.args[0], slice=ast.Constant(0)))
                if f.id == "len":
                    return "int"
                if f.id in ("int", "round", "bool"):
                    return "int" if f.id != "bool" else "bool"
                if f.id in ("min", "max"):
                    a, b = (self.type_of(x) for x in node.args)
                    return "double" if "double" in (a, b) else "int"
                if f.id == "abs":
                    return self.type_of(node.args[0])
                return "double"
            if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id == "math":
                return "bool" if f.attr in MATH_PREDICATES else "int" if f.attr in MATH_TO_INT else "double"
            ext = self.extern(node)
            if ext is not None:
                return ext.returns or "double"
            m = self.callee(node)[1]
            if m is not None and m.returns_value:
                return m.returns_value
            return "double"
        return "double"

    def cond(self, node) -> str:
        """``node`` as a condition (Python's truth value: and/or on ints allowed)."""
        return self.expr(node, condition=True)

    def expr(self, node, condition: bool = False) -> str:
        if isinstance(node, ast.BoolOp):
            return self._boolop(node, condition)
        if isinstance(node, ast.Name) and node.id in self.lists:
            if not condition:
                self.fail(node, "a list used as a value")
            return f"(l_{node.id}_n > 0)"
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            return f"(!{self.expr(node.operand, True)})"
        return self._expr(node)

    def _boolop(self, node, condition):
        for v in node.values:
            if self.type_of(v) != "bool" and not (condition and self.type_of(v) == "int"):
                self.fail(node, "and/or on a non-condition (Python returns the operand)")
        op = " && " if isinstance(node.op, ast.And) else " || "
        return "(" + op.join(self.expr(v, condition) for v in node.values) + ")"

    def hoist_tuple_call(self, node: ast.Call) -> str:
        """A call returning a tuple, evaluated before the statement into a temporary array."""
        target, method = self.callee(node)
        if method is None or not method.returns_tuple:
            self.fail(node, "a subscript of a call that does not return a tuple")
        self.tmp += 1
        name = f"t{self.tmp}"
        self.pending.append(f"double {name}[{method.returns_tuple}];")
        args = "".join(", " + self.arg_text(a) for a in node.args)
        self.pending.append(f"{method.cls.name}_{method.c_name}({target}{args}, {name});")
        return name

    def extern(self, node: ast.Call):
        """The :class:`Extern` of a call ``self.<name>(...)`` of a non-translated callable, or None."""
        f = node.func
        if (isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id == "self"
                and f.attr in self.cls.externs and f.attr not in self.cls._defs):
            return self.cls.externs[f.attr]
        return None

    def arg_text(self, node) -> str:
        """A call's argument: a number, or an array (passed as its pointer)."""
        ref, _ = self.array_ref(node)
        return ref if ref is not None else self.expr(node)

    def extern_call(self, node: ast.Call, out: str | None) -> str:
        ext = self.extern(node)
        if node.keywords:
            self.fail(node, "keyword arguments")
        args = ", ".join(self.arg_text(a) for a in node.args)
        return ext.c.format(args=args, out=out, sep=", " if node.args else "")

    def callee(self, node: ast.Call):
        """(C pointer to the struct, _Function) of a call of a translated method, else (None, None)."""
        f = node.func
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id == "self":
            if self.cls.method(f.attr) is not None:
                return "s", self.cls.methods[f.attr]
            sub = self.cls.field(f.attr)
            if isinstance(sub, tuple) and sub[0] == "struct":
                return f"&s->{f.attr}", sub[1].methods["__call__"]
        if (isinstance(f, ast.Attribute) and isinstance(f.value, ast.Attribute)
                and isinstance(f.value.value, ast.Name) and f.value.value.id == "self"):
            sub = self.cls.field(f.value.attr)
            if isinstance(sub, tuple) and sub[0] == "struct" and f.attr in sub[1].methods:
                return f"&s->{f.value.attr}", sub[1].methods[f.attr]
        return None, None

    def _expr(self, node) -> str:
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool):
                return "1" if v else "0"
            if isinstance(v, int):
                return str(v)
            if isinstance(v, float):
                return c_float(v)
            self.fail(node, "constant of this type")
        if isinstance(node, ast.Name):
            if node.id in self.locals:
                return f"l_{node.id}"
            if node.id in self.args:
                return f"a_{node.id}"
            if node.id in self.cls.constants:
                v = self.cls.constants[node.id]
                return str(v) if isinstance(v, int) and not isinstance(v, bool) else c_float(v)
            self.fail(node, "unknown name")
        if isinstance(node, ast.Attribute):
            if isinstance(node.value, ast.Name) and node.value.id == "self":
                m = self.cls.method(node.attr) if node.attr in self.cls._defs else None
                if m is not None and m.is_property:
                    return f"{self.cls.name}_{m.c_name}(s)"
                f = self.cls.field(node.attr)
                if f is None:
                    self.fail(node, "attribute not set in __init__")
                if not isinstance(f, str):
                    self.fail(node, "an array or object attribute used as a number")
                return f"s->{node.attr}"
            if isinstance(node.value, ast.Name) and node.value.id == "math" and node.attr in MATH_CONSTANTS:
                return c_float(MATH_CONSTANTS[node.attr])
            self.fail(node, "attribute")
        if isinstance(node, ast.Subscript):
            base = node.value
            ref, _ = self.array_ref(base)
            if ref is not None:
                return f"{ref}[{self.expr(node.slice)}]"
            if isinstance(base, ast.Call):
                tmp = self.hoist_tuple_call(base)
                return f"{tmp}[{self.expr(node.slice)}]"
            if (isinstance(node.value, ast.Name) and node.value.id == self.cls.params_arg
                    and isinstance(node.slice, ast.Constant) and isinstance(node.slice.value, str)):
                self.cls.params_used.add(node.slice.value)
                return f"p->{node.slice.value}"
            self.fail(node, "subscript (only p[\"name\"] of the parameters)")
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            if self.type_of(node.left) != "double":
                self.fail(node, "** of an int (Python's is exact, C's pow is not)")
            return f"pow({self.expr(node.left)}, (double)({self.expr(node.right)}))"
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.LShift):
            if self.type_of(node.left) != "int" or self.type_of(node.right) != "int":
                self.fail(node, "<< of floats")
            return f"({self.expr(node.left)} << {self.expr(node.right)})"
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.FloorDiv):
            if self.type_of(node.left) != "int" or self.type_of(node.right) != "int":
                self.fail(node, "// of floats")
            return f"py_floordiv_i({self.expr(node.left)}, {self.expr(node.right)})"
        if isinstance(node, ast.BinOp):
            op = _BINOPS.get(type(node.op))
            if op is None:
                self.fail(node, "operator")
            a, b = self.expr(node.left), self.expr(node.right)
            if op == "/":
                if self.type_of(node.left) != "double":
                    a = f"(double)({a})"
                if self.type_of(node.right) != "double":
                    b = f"(double)({b})"
            return f"({a} {op} {b})"
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return f"(-{self.expr(node.operand)})"
            if isinstance(node.op, ast.UAdd):
                return self.expr(node.operand)
            if isinstance(node.op, ast.Not):
                return f"(!{self.cond(node.operand)})"
            self.fail(node, "unary operator")
        if isinstance(node, ast.BoolOp):
            for v in node.values:
                if self.type_of(v) != "bool" and not (condition and self.type_of(v) == "int"):
                    self.fail(node, "and/or on a non-condition (Python returns the operand)")
            op = " && " if isinstance(node.op, ast.And) else " || "
            return "(" + op.join(self.expr(v) for v in node.values) + ")"
        if isinstance(node, ast.Compare):
            parts, left = [], node.left
            for op, right in zip(node.ops, node.comparators):
                c = _CMPOPS.get(type(op))
                if c is None:
                    self.fail(node, "comparison")
                parts.append(f"({self.expr(left)} {c} {self.expr(right)})")
                left = right
            return "(" + " && ".join(parts) + ")"
        if isinstance(node, ast.IfExp):
            return f"({self.cond(node.test)} ? {self.expr(node.body)} : {self.expr(node.orelse)})"
        if isinstance(node, ast.Call):
            return self.call(node)
        self.fail(node, "expression")

    def call(self, node: ast.Call) -> str:
        f, args = node.func, node.args
        if node.keywords:
            self.fail(node, "keyword arguments")
        if isinstance(f, ast.Name):
            if f.id in ("min", "max"):
                if len(args) != 2:
                    self.fail(node, "min/max of two arguments only")
                a, b = (self.expr(x) for x in args)
                t = self.type_of(node)
                name = "py_min" if f.id == "min" else "py_max"
                return f"{name}_{'d' if t == 'double' else 'i'}({a}, {b})"
            if f.id == "abs":
                a = self.expr(args[0])
                return f"fabs({a})" if self.type_of(args[0]) == "double" else f"abs({a})"
            if f.id == "sum" and len(args) == 1:
                if self.type_of(node) == "double":
                    self.fail(node, "sum of floats (Python 3.12+ sums floats with compensation; C would not)")
                n = self.length(args[0])
                items = [self.expr(ast.Subscript(value=args[0], slice=ast.Constant(i))) for i in range(n)]
                return "(" + " + ".join(["0"] + items) + ")"
            if f.id == "len" and len(args) == 1 and isinstance(args[0], ast.Name) and args[0].id in self.lists:
                return f"l_{args[0].id}_n"
            if f.id == "float":
                return f"((double)({self.expr(args[0])}))"
            if f.id == "int":
                return f"((int)({self.expr(args[0])}))"
            self.fail(node, "call")
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name):
            if f.value.id == "math":
                if f.attr in MATH_FUNCTIONS:
                    return f"{f.attr}({', '.join(self.expr(a) for a in args)})"
                if f.attr in MATH_PREDICATES:
                    return f"({MATH_PREDICATES[f.attr]}({self.expr(args[0])}) != 0)"
                if f.attr in MATH_TO_INT:
                    return f"((int){f.attr}({self.expr(args[0])}))"
                self.fail(node, "math function")
        target, m = self.callee(node)
        if m is not None:
            if m.returns_tuple:
                self.fail(node, "a tuple-returning method inside an expression")
            return f"{m.cls.name}_{m.c_name}({target}{''.join(', ' + self.arg_text(a) for a in args)})"
        ext = self.extern(node)
        if ext is not None:
            if ext.n_out:
                self.fail(node, "an extern returning a tuple inside an expression (assign it to a name)")
            return self.extern_call(node, None)
        self.fail(node, "call")

    def array_ref(self, node):
        """(C text of the array, element type) of an array attribute, alias, argument or local list."""
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "self":
            f = self.cls.field(node.attr)
            if isinstance(f, tuple) and f[0] == "array":
                return f"s->{node.attr}", f[1]
        if isinstance(node, ast.Name):
            if node.id in self.aliases:
                f = self.cls.field(self.aliases[node.id])
                return f"s->{self.aliases[node.id]}", f[1]
            if node.id in self.arrays:
                return f"a_{node.id}", self.arrays[node.id][0]
            if node.id in self.local_arrays:
                return f"l_{node.id}", self.local_arrays[node.id][0]
            if node.id in self.lists:
                return f"l_{node.id}", self.lists[node.id] or "double"
        return None, None

    def length(self, node) -> int:
        """Length of an array attribute or argument."""
        if isinstance(node, ast.Name) and node.id in self.aliases:
            return self.cls.field(self.aliases[node.id])[2]
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "self":
            f = self.cls.field(node.attr)
            if isinstance(f, tuple) and f[0] == "array":
                return f[2]
        if isinstance(node, ast.Name) and node.id in self.arrays:
            return self.arrays[node.id][1]
        if isinstance(node, ast.Name) and node.id in self.local_arrays:
            return self.local_arrays[node.id][1]
        self.fail(node, "not an array of known length")

    # ------------------------------------------------------------------ statements
    def declare(self, name: str, value) -> None:
        t = self.type_of(value)
        old = self.locals.get(name)
        if old is None:
            self.locals[name] = "double" if t == "double" else ("bool" if t == "bool" else "int")
        elif old != "double" and t == "double":
            self.locals[name] = "double"

    def target(self, node) -> str:
        if isinstance(node, ast.Name):
            return f"a_{node.id}" if node.id in self.args else f"l_{node.id}"
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "self":
            if self.node.name == "__init__":
                return f"s->{node.attr}"
            if not isinstance(self.cls.field(node.attr), str):
                self.fail(node, "attribute not set in __init__ (or not a number)")
            return f"s->{node.attr}"
        if isinstance(node, ast.Subscript):
            return self.expr(node)
        self.fail(node, "assignment target")

    def _local_kind(self, tgt, value, indent: str) -> bool:
        """``x = []`` (a local list) or ``x = self.array`` (an alias): no value to store."""
        if not isinstance(tgt, ast.Name):
            return False
        if isinstance(value, ast.List) and not value.elts:
            self.lists[tgt.id] = self.lists.get(tgt.id)
            self.lines.append(f"{indent}l_{tgt.id}_n = 0;")
            return True
        if isinstance(value, ast.Attribute) and isinstance(value.value, ast.Name) and value.value.id == "self":
            f = self.cls.field(value.attr)
            if isinstance(f, tuple) and f[0] == "array":
                self.aliases[tgt.id] = value.attr
                return True
        return False

    def assign(self, targets, value, indent: str) -> None:
        if len(targets) != 1:
            self.fail(value, "chained assignment")
        tgt = targets[0]
        if self._local_kind(tgt, value, indent):
            return
        if isinstance(value, ast.Call) and self.extern(value) is not None and self.extern(value).n_out:
            ext = self.extern(value)
            if not isinstance(tgt, ast.Name) or tgt.id in self.locals or tgt.id in self.args:
                self.fail(value, "an extern's tuple goes into a local name of its own")
            old = self.local_arrays.setdefault(tgt.id, (ext.out_type, ext.n_out))
            if old != (ext.out_type, ext.n_out):
                self.fail(value, "a local array of two shapes")
            self.lines.append(f"{indent}{self.extern_call(value, 'l_' + tgt.id)};")
            return
        if isinstance(tgt, ast.Attribute) and self.node.name != "__init__":
            ref, _ = self.array_ref(tgt)
            if ref is not None:
                n = self.length(tgt)
                if isinstance(value, ast.Tuple):
                    if len(value.elts) != n:
                        self.fail(value, f"{len(value.elts)} values into an array of {n}")
                    temps = []
                    for v in value.elts:
                        self.tmp += 1
                        temps.append(f"t{self.tmp}")
                        typ = "double" if self.type_of(v) == "double" else "int"
                        self.lines.append(f"{indent}const {typ} t{self.tmp} = {self.expr(v)};")
                    self.lines += [f"{indent}{ref}[{i}] = {t};" for i, t in enumerate(temps)]
                    return
                src, _ = self.array_ref(value)
                if src is not None:
                    if self.length(value) != n:
                        self.fail(value, "arrays of different lengths")
                    self.locals.setdefault("_i", "int")
                    self.lines.append(f"{indent}for (l__i = 0; l__i < {n}; l__i++) {ref}[l__i] = {src}[l__i];")
                    return
                self.fail(value, "an array attribute set from something else than a tuple or an array")
        if isinstance(tgt, ast.Tuple) and isinstance(value, ast.Tuple) and len(tgt.elts) == len(value.elts):
            rest = [(t, v) for t, v in zip(tgt.elts, value.elts) if not self._local_kind(t, v, indent)]
            if not rest:
                return
            tgt = ast.Tuple(elts=[t for t, _ in rest])
            value = ast.Tuple(elts=[v for _, v in rest])
        if isinstance(tgt, ast.Tuple) and not isinstance(value, ast.Tuple):
            n = self.length(value)
            if n != len(tgt.elts):
                self.fail(value, f"unpacking {n} values into {len(tgt.elts)}")
            value = ast.Tuple(elts=[ast.Subscript(value=value, slice=ast.Constant(i)) for i in range(n)])
        if isinstance(tgt, ast.Tuple):
            if not isinstance(value, ast.Tuple) or len(value.elts) != len(tgt.elts):
                self.fail(value, "tuple assignment needs a tuple of the same length")
            temps = []
            for t, v in zip(tgt.elts, value.elts):
                self.tmp += 1
                temps.append((t, v, f"t{self.tmp}", self.type_of(v)))
            for _, v, name, typ in temps:
                self.lines.append(f"{indent}const {'double' if typ == 'double' else 'int'} {name} = {self.expr(v)};")
            for t, v, name, _ in temps:
                self._store(t, v, name, indent)
            return
        if self._array_init(tgt, value, indent):
            return
        self._store(tgt, value, self.expr(value), indent)

    def _array_init(self, tgt, value, indent: str) -> bool:
        """``self.x = [c] * n`` in __init__ (``n`` an int or a module-level int constant): an array
        field of n copies of c."""
        if not (self.node.name == "__init__" and isinstance(tgt, ast.Attribute) and isinstance(value, ast.BinOp)
                and isinstance(value.op, ast.Mult) and isinstance(value.left, ast.List) and len(value.left.elts) == 1
                and (isinstance(value.right, ast.Constant) and isinstance(value.right.value, int)
                     or isinstance(value.right, ast.Name) and isinstance(self.cls.constants.get(value.right.id), int))):
            return False
        n = value.right.value if isinstance(value.right, ast.Constant) else self.cls.constants[value.right.id]
        c = value.left.elts[0]
        t = self.type_of(c)
        self.cls.fields[tgt.attr] = ("array", "double" if t == "double" else "int", n)
        self.locals.setdefault("_i", "int")
        self.lines.append(f"{indent}for (l__i = 0; l__i < {n}; l__i++) s->{tgt.attr}[l__i] = {self.expr(c)};")
        return True

    def _store(self, tgt, value, text: str, indent: str) -> None:
        if isinstance(tgt, ast.Name) and tgt.id in self.arrays:
            self.fail(tgt, "assignment to an array argument")
        if isinstance(tgt, ast.Name) and tgt.id not in self.args:
            self.declare(tgt.id, value)
        elif self.node.name == "__init__" and isinstance(tgt, ast.Attribute):
            t = self.type_of(value)
            self.cls.fields.setdefault(tgt.attr, "double" if t == "double" else "int")
        self.lines.append(f"{indent}{self.target(tgt)} = {text};")

    def stmt(self, node, indent: str) -> None:
        mark = len(self.lines)
        self._stmt(node, indent)
        if self.pending:
            self.lines[mark:mark] = [indent + line for line in self.pending]
            self.pending = []

    def _stmt(self, node, indent: str) -> None:
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            return                                          # docstring
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Call):
            f = node.value.func
            if (isinstance(f, ast.Attribute) and f.attr == "append" and isinstance(f.value, ast.Name)
                    and f.value.id in self.lists and len(node.value.args) == 1):
                name, item = f.value.id, node.value.args[0]
                t = self.type_of(item)
                t = "double" if t == "double" else "int"
                if self.lists[name] not in (None, t):
                    self.fail(node, "a list of mixed types")
                self.lists[name] = t
                self.lines.append(f"{indent}if (l_{name}_n < {LIST_CAPACITY}) l_{name}[l_{name}_n++] = {self.expr(item)};")
                return
            self.lines.append(f"{indent}{self.expr(node.value)};")
            return
        if isinstance(node, ast.Assign):
            return self.assign(node.targets, node.value, indent)
        if isinstance(node, ast.AnnAssign) and node.value is not None:
            return self.assign([node.target], node.value, indent)
        if isinstance(node, ast.AugAssign):
            op = _BINOPS.get(type(node.op))
            if op is None:
                self.fail(node, "augmented operator")
            load = ast.BinOp(left=_load(node.target), op=node.op, right=node.value)
            ast.copy_location(load, node)
            return self.assign([node.target], load, indent)
        if isinstance(node, ast.If):
            test = self.cond(node.test)
            if self.pending:                         # a hoisted call belongs before the if
                self.lines += [indent + line for line in self.pending]
                self.pending = []
            self.lines.append(f"{indent}if ({test}) {{")
            for s in node.body:
                self.stmt(s, indent + "    ")
            if node.orelse:
                self.lines.append(f"{indent}}} else {{")
                for s in node.orelse:
                    self.stmt(s, indent + "    ")
            self.lines.append(f"{indent}}}")
            return
        if (isinstance(node, ast.For) and isinstance(node.target, ast.Tuple) and len(node.target.elts) == 2
                and isinstance(node.iter, ast.Call) and isinstance(node.iter.func, ast.Name)
                and node.iter.func.id == "enumerate" and len(node.iter.args) == 1 and not node.orelse):
            i, v = node.target.elts
            ref, t = self.array_ref(node.iter.args[0])
            if ref is None or not isinstance(i, ast.Name) or not isinstance(v, ast.Name):
                self.fail(node, "enumerate over an array of known length")
            n = self.length(node.iter.args[0])
            self.locals.setdefault(i.id, "int")
            self.locals[v.id] = "double" if t == "double" else self.locals.get(v.id, "int")
            self.lines.append(f"{indent}for (l_{i.id} = 0; l_{i.id} < {n}; l_{i.id}++) {{")
            self.lines.append(f"{indent}    l_{v.id} = {ref}[l_{i.id}];")
            for st in node.body:
                self.stmt(st, indent + "    ")
            self.lines.append(f"{indent}}}")
            return
        if isinstance(node, ast.For):
            it = node.iter
            if not (isinstance(node.target, ast.Name) and isinstance(it, ast.Call) and isinstance(it.func, ast.Name)
                    and it.func.id == "range" and 1 <= len(it.args) <= 2 and not node.orelse):
                self.fail(node, "for loop (only for i in range(a[, b]))")
            lo, hi = (ast.Constant(0), it.args[0]) if len(it.args) == 1 else it.args
            self.locals.setdefault(node.target.id, "int")
            v = f"l_{node.target.id}"
            self.tmp += 1
            end = f"t{self.tmp}"                        # the bound, evaluated once as Python's range
            self.lines.append(f"{indent}const int {end} = {self.expr(hi)};")
            self.lines.append(f"{indent}for ({v} = {self.expr(lo)}; {v} < {end}; {v}++) {{")
            for s in node.body:
                self.stmt(s, indent + "    ")
            self.lines.append(f"{indent}}}")
            return
        if isinstance(node, ast.While):
            if node.orelse:
                self.fail(node, "while ... else")
            test = self.cond(node.test)
            if self.pending:
                self.fail(node, "a hoisted call in a while condition (evaluated once in C)")
            self.lines.append(f"{indent}while ({test}) {{")
            for st in node.body:
                self.stmt(st, indent + "    ")
            self.lines.append(f"{indent}}}")
            return
        if isinstance(node, ast.Return):
            if node.value is None:
                self.lines.append(f"{indent}return;")
            elif isinstance(node.value, ast.Tuple) and any(isinstance(e, ast.Name) and e.id in self.lists
                                                            for e in node.value.elts):
                kinds = ["l" if isinstance(e, ast.Name) and e.id in self.lists else "s" for e in node.value.elts]
                if self.list_returns not in (None, kinds):
                    self.fail(node, "returns of different shapes")
                self.list_returns = kinds
                self._return_types = [(self.lists[e.id] or "double") if kind == "l"
                                      else ("double" if self.type_of(e) == "double" else "int")
                                      for e, kind in zip(node.value.elts, kinds)]
                for k, (e, kind) in enumerate(zip(node.value.elts, kinds)):
                    if kind == "l":
                        self.lines.append(f"{indent}for (l__i = 0; l__i < l_{e.id}_n; l__i++) ret{k}[l__i] = l_{e.id}[l__i];")
                        self.lines.append(f"{indent}*ret{k}_n = l_{e.id}_n;")
                    else:
                        self.lines.append(f"{indent}*ret{k} = {self.expr(e)};")
                self.locals.setdefault("_i", "int")
                self.lines.append(f"{indent}return;")
            elif isinstance(node.value, ast.Tuple):
                n = len(node.value.elts)
                if self.returns_tuple not in (0, n):
                    self.fail(node, "returns of different lengths")
                self.returns_tuple = n
                temps = []
                for v in node.value.elts:
                    self.tmp += 1
                    temps.append(f"t{self.tmp}")
                    self.lines.append(f"{indent}const double t{self.tmp} = {self.expr(v)};")
                for i, name in enumerate(temps):
                    self.lines.append(f"{indent}out[{i}] = {name};")
                self.lines.append(f"{indent}return;")
            else:
                t = self.type_of(node.value)
                self.returns_value = "double" if t == "double" else "int"
                self.lines.append(f"{indent}return {self.expr(node.value)};")
            return
        if isinstance(node, ast.Pass):
            return
        if isinstance(node, ast.Try):
            return self._try_float(node, indent)
        self.fail(node, "statement")

    def _try_float(self, node: ast.Try, indent: str) -> None:
        """``try: v = float(e) except (TypeError, ValueError): v = math.nan``: a C number is a number,
        so only the conversion is kept (the handler is for Python objects that are not numbers)."""
        ok = (len(node.body) == 1 and isinstance(node.body[0], ast.Assign) and len(node.handlers) == 1
              and not node.orelse and not node.finalbody and len(node.handlers[0].body) == 1)
        if ok:
            b, h = node.body[0], node.handlers[0].body[0]
            ok = (isinstance(b.value, ast.Call) and isinstance(b.value.func, ast.Name) and b.value.func.id == "float"
                  and isinstance(h, ast.Assign) and ast.unparse(h.targets[0]) == ast.unparse(b.targets[0])
                  and ast.unparse(h.value) == "math.nan")
        if not ok:
            self.fail(node, "try (only `try: v = float(e) except ...: v = math.nan`)")
        self.assign(node.body[0].targets, node.body[0].value, indent)

    def translate(self) -> None:
        a = self.node.args
        if a.vararg or a.kwarg or a.kwonlyargs:
            self.fail(self.node, "signature (positional arguments only)")
        names = [x.arg for x in a.args]
        if not names or names[0] != "self":
            self.fail(self.node, "a method's first argument must be self")
        for x in a.args[1:]:
            if self.node.name == "__init__" and x.arg == self.cls.params_arg:
                continue
            given = self.cls.arg_types.get((self.node.name, x.arg))
            if given is not None:
                self.arrays[x.arg] = given
                continue
            ann = x.annotation.id if isinstance(x.annotation, ast.Name) else "float"
            if ann not in C_TYPES:
                self.fail(x, f"argument type {ann}")
            self.args[x.arg] = "bool" if ann == "bool" else C_TYPES[ann]
        for s in self.node.body:
            self.stmt(s, "    ")

    def c_text(self) -> str:
        cls = self.cls
        params = [f"{cls.name} *s"]
        if self.node.name == "__init__":
            name = f"{cls.name}_init"
            if cls.params_arg:
                params.append("const Params *p")
        else:
            name = f"{cls.name}_{self.c_name}"
        a = self.node.args.args[1:]
        for x in a:
            if x.arg in self.args:
                t = self.args[x.arg]
                params.append(f"{'int' if t == 'bool' else t} a_{x.arg}")
            elif x.arg in self.arrays:
                params.append(f"const {self.arrays[x.arg][0]} *a_{x.arg}")
        if self.returns_tuple:
            params.append("double *out")
        for k, kind in enumerate(self.list_returns or ()):
            e = self._return_types[k]
            params.append(f"{e} *ret{k}" + (f", int *ret{k}_n" if kind == "l" else ""))
        ret = self.returns_value or "void"
        decl = [f"    {'double' if t == 'double' else 'int'} l_{n};" for n, t in self.locals.items()]
        decl += [f"    {t or 'double'} l_{n}[{LIST_CAPACITY}];\n    int l_{n}_n;" for n, t in self.lists.items()]
        decl += [f"    {t} l_{n}[{k}];" for n, (t, k) in self.local_arrays.items()]
        doc = ast.get_docstring(self.node)
        head = [f"/* {cls.name}.{self.node.name}" + (f": {doc.splitlines()[0]}" if doc else "") + " */"]
        return "\n".join(head + [f"static {ret} {name}({', '.join(params)})", "{"] + decl + self.lines + ["}"])


def _load(target):
    if isinstance(target, ast.Name):
        return ast.Name(id=target.id, ctx=ast.Load())
    if isinstance(target, ast.Subscript):
        return ast.Subscript(value=target.value, slice=target.slice, ctx=ast.Load())
    return ast.Attribute(value=target.value, attr=target.attr, ctx=ast.Load())


class Extern:
    """A callable attribute of the class the C gets from elsewhere (generated code): ``c`` its C
    text with ``{args}`` (the arguments, arrays as pointers), ``{sep}`` (", " if there are
    arguments) and ``{out}`` (the local array it fills, ``n_out`` items of ``out_type``);
    ``returns``: the C type of its value when used in an expression (n_out 0)."""

    def __init__(self, c: str, n_out: int = 0, out_type: str = "double", returns: str | None = None):
        self.c, self.n_out, self.out_type, self.returns = c, n_out, out_type, returns


class ClassTranslator:
    """``ClassTranslator(cls).struct()`` / ``.functions()``: the C of a class in the subset.

    With ``instance`` (an object of ``cls``), only the methods named in ``methods`` are
    translated and the attributes they use are typed from the instance (float -> double,
    int/bool -> int, a tuple/list of numbers -> an array, an object of a class in ``subs``
    (translated already) -> that struct); ``arg_types[(method, arg)] = (C type, length)`` makes
    an argument an array.  The struct then holds only the attributes the methods use."""

    def __init__(self, cls: type, constants: dict | None = None, instance=None, methods=None,
                 arg_types: dict | None = None, subs: dict | None = None, name: str | None = None,
                 externs: dict | None = None, extra_fields: tuple = ()):
        self.cls, self.name = cls, name or cls.__name__
        self.externs = dict(externs or {})
        self.extra_fields = tuple(extra_fields)
        src = textwrap.dedent(inspect.getsource(cls))
        tree = ast.parse(src).body[0]
        if not isinstance(tree, ast.ClassDef):
            raise Unsupported(f"{cls!r}: not a class")
        module = inspect.getmodule(cls)
        self.constants = {k: v for k, v in vars(module).items()
                          if isinstance(v, (int, float)) and not isinstance(v, bool) and k.isupper()}
        self.constants.update(constants or {})
        self.instance = instance
        self.arg_types = dict(arg_types or {})
        self.subs = dict(subs or {})
        self.fields: dict = {}
        self.params_used: set[str] = set()
        self.methods: dict[str, _Function] = {}
        defs = [n for n in tree.body if isinstance(n, ast.FunctionDef)]
        init = next((d for d in defs if d.name == "__init__"), None)
        self.params_arg = None
        if instance is None:
            if init is not None:
                args = [x.arg for x in init.args.args]
                self.params_arg = "p" if "p" in args else None
            ordered = ([init] if init else []) + [d for d in defs if d.name != "__init__"]
        else:
            by_name = {d.name: d for d in defs}
            missing = [m for m in methods or () if m not in by_name]
            if missing:
                raise Unsupported(f"{self.name}: no methods {missing}")
            ordered = [by_name[m] for m in methods or ()]
        self._defs = {d.name: d for d in ordered}
        self._busy: set[str] = set()
        for d in ordered:
            self.method(d.name)

    def method(self, name: str):
        """The translated method ``name`` (translated now if it is called before its turn), or None."""
        if name in self.methods:
            return self.methods[name]
        d = self._defs.get(name)
        if d is None:
            return None
        if name in self._busy:
            raise Unsupported(f"{self.name}.{name}: recursion")
        self._busy.add(name)
        prop = [ast.unparse(x) for x in d.decorator_list] == ["property"]
        if d.decorator_list and not prop:
            raise Unsupported(f"{self.name}.{d.name}: decorators")
        f = _Function(self, d)
        f.is_property = prop
        f.translate()
        self.methods[name] = f
        self._busy.discard(name)
        return f

    def field(self, name: str):
        """Type of attribute ``name``: 'double' / 'int', ('array', type, n), ('struct', translator), None."""
        if name in self.fields or self.instance is None:
            return self.fields.get(name)
        if name not in vars(self.instance):
            return None
        v = vars(self.instance)[name]
        if isinstance(v, bool) or isinstance(v, int):
            t = "int"
        elif isinstance(v, float):
            t = "double"
        elif isinstance(v, (list, tuple)) and v and all(isinstance(x, (int, float)) for x in v):
            t = ("array", "double" if any(isinstance(x, float) for x in v) else "int", len(v))
        elif type(v) in self.subs:
            t = ("struct", self.subs[type(v)])
        else:
            raise Unsupported(f"{self.name}.{name}: attribute of type {type(v).__name__} is outside the subset")
        self.fields[name] = t
        return t

    def struct(self) -> str:
        fields = []
        for n, t in self.fields.items():
            if isinstance(t, str):
                fields.append(f"    {'double' if t == 'double' else 'int'} {n};")
            elif t[0] == "array":
                fields.append(f"    {t[1]} {n}[{t[2]}];")
            else:
                fields.append(f"    {t[1].name} {n};")
        extra = [f"    {line}" for line in self.extra_fields]
        return "\n".join([f"typedef struct {{  /* {self.cls.__module__}.{self.cls.__name__} */"] + fields
                         + (["    /* C-only members: the generated code the Python keeps in closures */"] + extra
                            if extra else []) + [f"}} {self.name};"])

    def functions(self) -> str:
        """Prototypes, then the functions, in the class's order."""
        ordered = [self.methods[n] for n in self._defs]
        texts = [f.c_text() for f in ordered]
        protos = [t.split("\n")[1] + ";" for t in texts]
        return "\n".join(protos) + "\n\n" + "\n\n".join(texts)

    def flat_fields(self) -> list[tuple[str, tuple]]:
        """Every number of the struct, nested ones too: (C member path, Python attribute path)."""
        out = []
        for n, t in self.fields.items():
            if isinstance(t, str):
                out.append((n, (n,)))
            elif t[0] == "array":
                out += [(f"{n}[{i}]", (n, i)) for i in range(t[2])]
            else:
                out += [(f"{n}.{c}", (n,) + py) for c, py in t[1].flat_fields()]
        return out

    def state_functions(self) -> str:
        """``<Name>_load(s, v)`` / ``<Name>_store(s, v)``: the struct from / to ``v[]`` (doubles, in
        :meth:`flat_fields` order), and ``<NAME>_N_STATE``."""
        flat = self.flat_fields()
        types = []
        for c, py in flat:
            t = self.field(py[0])
            for part in py[1:]:
                if isinstance(t, tuple) and t[0] == "struct":
                    t = t[1].field(part)
            types.append(t if isinstance(t, str) else t[1])
        # runs of consecutive elements of one array as loops (a state of ~1800 doubles as straight-line
        # code took gcc -O2 20 s): (first flat index, C base, first element, count, type)
        runs = []
        for i, ((c, _), t) in enumerate(zip(flat, types)):
            m = re.fullmatch(r"(.*)\[(\d+)\]", c)
            base, k = (m.group(1), int(m.group(2))) if m else (c, None)
            last = runs[-1] if runs else None
            if (k is not None and last is not None and last[2] is not None and last[1] == base and last[4] == t
                    and last[2] + last[3] == k and last[0] + last[3] == i):
                runs[-1] = (last[0], base, last[2], last[3] + 1, t)
            else:
                runs.append((i, base, k, 1, t))
        load, store = [], []
        for i, base, k, n, t in runs:
            cast = "(int)" if t == "int" else ""
            if k is None or n == 1:
                c = base if k is None else f"{base}[{k}]"
                load.append(f"    s->{c} = {cast}v[{i}];")
                store.append(f"    v[{i}] = (double)s->{c};")
            else:
                load.append(f"    for (j = 0; j < {n}; j++) s->{base}[{k} + j] = {cast}v[{i} + j];")
                store.append(f"    for (j = 0; j < {n}; j++) v[{i} + j] = (double)s->{base}[{k} + j];")
        decl = ["    int j;"] if any(k is not None and n > 1 for _, _, k, n, _ in runs) else []
        unused = ["    (void)j;"] if decl else []
        return "\n".join([f"#define {self.name.upper()}_N_STATE {len(flat)}",
                          f"static void {self.name}_load({self.name} *s, const double *v)", "{", *decl, *load,
                          *unused, "}", "",
                          f"static void {self.name}_store(const {self.name} *s, double *v)", "{", *decl, *store,
                          *unused, "}"])


PRELUDE = """\
/* Python's min/max of two numbers: min(a, b) = b if b < a else a (NaN as in Python) */
static inline double py_min_d(double a, double b) { return b < a ? b : a; }
static inline double py_max_d(double a, double b) { return b > a ? b : a; }
static inline int py_min_i(int a, int b) { return b < a ? b : a; }
static inline int py_max_i(int a, int b) { return b > a ? b : a; }
/* Python's // on ints: rounds toward minus infinity */
static inline int py_floordiv_i(int a, int b) { int q = a / b; return (q * b != a && ((a < 0) != (b < 0))) ? q - 1 : q; }
"""


def params_struct(names) -> str:
    """``typedef struct Params``: one double per parameter name (the supervisor's settings)."""
    return "\n".join(["typedef struct {  /* rfdi_fmu.settings.PARAMETERS, in order */"]
                     + [f"    double {n};" for n in names] + ["} Params;"])

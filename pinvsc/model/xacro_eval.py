"""The expressions of a xacro file, evaluated without running code.

xacro evaluates ``${...}`` and ``$(eval ...)`` with Python's ``eval``; its
``safe_eval`` only refuses names with ``__`` and is no sandbox (a generator's
``gi_frame.f_back.f_globals`` reaches ``os.system``), and ``$(eval ...)``
runs with all of Python's builtins. :func:`evaluate` replaces both: it walks
the expression's syntax tree itself, with Python's own semantics for what it
allows and a refusal (:class:`ExpressionRefused`) for anything else.

Allowed (docs/bring-your-own-arm.md, "A xacro file is code"):
literals (numbers, text, ``True``/``False``/``None``), tuples, lists, sets
and dicts of them; names (xacro properties, macro parameters, the
substitution arguments of ``$(eval)``); arithmetic, comparisons, ``and`` /
``or`` / ``not``, ``x if c else y``, indexing and slicing, f-strings and
``%`` formatting; ``ns.name`` on xacro namespaces and YAML dictionaries
(``xacro.load_yaml(...)``, ``math.pi``, ``limits.lower``); calls of the
functions of :func:`allowed_functions` and of a few text, list and dict
methods (:data:`METHODS`).

Refused: names and attributes that start with ``__``, any other attribute
(frames, generators, functions, classes), lambdas, comprehensions and
generator expressions, ``:=``, ``*``/``**`` unpacking, calls of anything
else (``type``, ``vars``, ``getattr``, ``eval``, ``open``, ``__import__`` are
not reachable), and results beyond :data:`MAX_ITEMS` items or
:data:`MAX_INT_BITS` bits (``9**9**9``, ``'x' * 10**10``), which would hang
the loader instead of failing.
"""

from __future__ import annotations

import ast
import builtins
import math
import operator
import re
from collections.abc import Callable, Mapping

MAX_ITEMS = 1_000_000  # longest text, list or tuple an expression may build, and the most items and
# characters any value may hold, counted through its nested lists, tuples, sets and dicts ([p, p, p, p] four
# levels deep is small to build and 4**n to print)
MAX_INT_BITS = 1_000_000  # largest integer an expression may build
MAX_WIDTH = 10_000  # widest field of a format (%-formatting, f-string)
MAX_DEPTH = 200  # deepest nesting of an expression

# The callables of xacro's global symbols an expression may call (xacro 2.x names them so).
BUILTINS = ("list", "dict", "tuple", "set", "frozenset", "len", "str", "float", "int", "bool", "min", "max",
            "round", "abs", "sum", "sorted", "range", "all", "any", "divmod", "enumerate", "zip", "reversed",
            "map", "filter", "ord", "repr", "slice", "isinstance")
XACRO_FUNCTIONS = ("load_yaml", "abs_filename", "dotify", "arg", "message", "warning", "error",
                   "print_location", "fatal", "tokenize")
# math's functions that can take minutes on integers of a few digits (factorial(10**7)): left out.
MATH_LEFT_OUT = frozenset({"factorial", "comb", "perm", "prod"})
METHODS = {
    str: frozenset({"split", "rsplit", "splitlines", "strip", "lstrip", "rstrip", "startswith", "endswith",
                    "lower", "upper", "title", "capitalize", "casefold", "swapcase", "replace", "join", "find",
                    "rfind", "index", "rindex", "count", "isdigit", "isalpha", "isalnum", "isspace", "islower",
                    "isupper", "isnumeric", "isdecimal", "partition", "rpartition", "removeprefix",
                    "removesuffix"}),
    list: frozenset({"index", "count"}),
    tuple: frozenset({"index", "count"}),
    dict: frozenset({"get", "keys", "values", "items"}),
}
_OPERATORS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
              ast.FloorDiv: operator.floordiv, ast.Mod: operator.mod, ast.Pow: operator.pow,
              ast.LShift: operator.lshift, ast.RShift: operator.rshift, ast.BitAnd: operator.and_,
              ast.BitOr: operator.or_, ast.BitXor: operator.xor}
_UNARY = {ast.UAdd: operator.pos, ast.USub: operator.neg, ast.Not: operator.not_, ast.Invert: operator.invert}
_COMPARE = {ast.Eq: operator.eq, ast.NotEq: operator.ne, ast.Lt: operator.lt, ast.LtE: operator.le,
            ast.Gt: operator.gt, ast.GtE: operator.ge, ast.In: lambda a, b: a in b,
            ast.NotIn: lambda a, b: a not in b, ast.Is: operator.is_, ast.IsNot: operator.is_not}
_WHAT = {ast.Lambda: "a lambda", ast.GeneratorExp: "a generator expression", ast.ListComp: "a comprehension",
         ast.SetComp: "a comprehension", ast.DictComp: "a comprehension", ast.NamedExpr: "an assignment (:=)",
         ast.Starred: "* unpacking", ast.Await: "await", ast.Yield: "yield", ast.YieldFrom: "yield",
         ast.MatMult: "the @ operator"}
_WIDTHS = re.compile(r"%[-#0 +]*(\*|\d+)?(?:\.(\*|\d+))?")


class ExpressionRefused(Exception):
    """An expression uses what :mod:`pinvsc.model.xacro_eval` does not allow (``reason`` says what)."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


def allowed_functions(symbols: Mapping[str, object], namespaces: Mapping[str, tuple]) -> dict[int, Callable]:
    """``id(function) -> function to call`` for the functions of ``symbols`` an expression may call.

    ``namespaces`` maps a namespace of ``symbols`` (``python``, ``math``,
    ``xacro``) to the names it may give; top-level names are looked up too.
    ``range`` and ``round`` are replaced by size-checked versions.
    """
    found: dict[int, Callable] = {}

    def allow(obj, name):
        if callable(obj):
            found[id(obj)] = _GUARDS.get(name, lambda f: f)(obj)

    for ns, names in namespaces.items():
        space = symbols.get(ns, {}) if ns else symbols
        for name in names:
            if name in space:
                allow(space[name], name)
    return found


def math_names() -> tuple[str, ...]:
    """The functions and constants of :mod:`math` an expression may use."""
    return tuple(k for k in vars(math) if not k.startswith("_") and k not in MATH_LEFT_OUT)


def _checked_range(f):
    def checked(*args):
        if len(range(*args)) > MAX_ITEMS:
            raise ExpressionRefused(f"range{args} has more than {MAX_ITEMS} items")
        return f(*args)
    return checked


def _checked_sum(f):
    def checked(*args, **kwargs):
        start = args[1] if len(args) > 1 else kwargs.get("start", 0)
        if not isinstance(start, (int, float)):
            raise ExpressionRefused("sum() of lists or texts (a start that is not a number) is not allowed")
        return f(*args, **kwargs)
    return checked


def _checked_round(f):
    def checked(*args, **kwargs):
        ndigits = args[1] if len(args) > 1 else kwargs.get("ndigits")
        if isinstance(ndigits, int) and abs(ndigits) > MAX_WIDTH:
            raise ExpressionRefused(f"round(..., {ndigits}): more than {MAX_WIDTH} digits")
        return f(*args, **kwargs)
    return checked


_GUARDS = {"range": _checked_range, "round": _checked_round, "sum": _checked_sum}
_WEIGHED = ("Name", "Attribute", "Call", "BinOp", "List", "Tuple", "Set", "Dict", "JoinedStr")  # nodes whose
# value is weighed (:func:`check_weight`); the others are parts of a weighed value, or numbers


def evaluate(expr: str, lookup: Callable[[str], object], functions: Mapping[int, Callable],
             namespaces: tuple[type, ...] = (), methods: bool = True) -> object:
    """The value of ``expr``, or :class:`ExpressionRefused`.

    Args:
        lookup: a name's value (KeyError when it has none).
        functions: what :func:`allowed_functions` gives: the only callables called.
        namespaces: the types whose ``obj.name`` is ``obj``'s item ``name``
            (xacro's ``NameSpace`` and ``YamlDictWrapper``).
        methods: whether the :data:`METHODS` of text, lists and dicts may be called.
    Raises:
        SyntaxError: ``expr`` is not a Python expression.
    """
    tree = ast.parse(expr.strip(), mode="eval")
    try:
        return _Walk(lookup, functions, namespaces, methods).value(tree.body, 0)
    except RecursionError:
        raise ExpressionRefused("the expression nests too deep") from None


class _Walk:
    """The tree walk of :func:`evaluate`: one method per allowed kind of node."""

    def __init__(self, lookup, functions, namespaces, methods):
        self.lookup, self.functions, self.namespaces, self.methods = lookup, functions, namespaces, methods

    def value(self, node, depth):
        if depth > MAX_DEPTH:
            raise ExpressionRefused(f"the expression nests deeper than {MAX_DEPTH} levels")
        kind = type(node).__name__
        rule = getattr(self, "_" + kind, None)
        if rule is None:
            raise ExpressionRefused(f"{_WHAT.get(type(node), kind)} is not allowed")
        result = rule(node, depth + 1)
        if kind in _WEIGHED:
            check_weight(result)
        return result

    def values(self, nodes, depth):
        return [self.value(n, depth) for n in nodes]

    def _Constant(self, node, depth):
        if node.value is not None and not isinstance(node.value, (int, float, str)):
            raise ExpressionRefused(f"a literal of type {type(node.value).__name__} is not allowed")
        return node.value

    def _Name(self, node, depth):
        if node.id.startswith("__"):
            raise ExpressionRefused(f"the name {node.id!r} is not allowed (names that start with __)")
        try:
            return self.lookup(node.id)
        except KeyError:
            if node.id in vars(builtins):  # open, eval, exec, getattr, compile ...: Python's, not the file's
                hint = f"; xacro has it as python.{node.id}" if node.id in BUILTINS else ""
                raise ExpressionRefused(f"the name {node.id!r} is not allowed (Python's builtins are not "
                                        f"available, only the functions xacro lists{hint})") from None
            raise NameError(f"name {node.id!r} is not defined") from None

    def _Attribute(self, node, depth):
        return self.member(self.value(node.value, depth), node.attr)

    def member(self, obj, name):
        """``obj.name`` where ``obj`` is a xacro namespace or YAML dictionary, whose items ``.`` reads."""
        if name.startswith("__"):
            raise ExpressionRefused(f"the attribute {name!r} is not allowed (names that start with __)")
        if not isinstance(obj, self.namespaces):
            raise ExpressionRefused(f"the attribute .{name} of a {type(obj).__name__} is not allowed "
                                    "(only a xacro namespace's or a YAML dictionary's entries)")
        if hasattr(type(obj), name) or name in getattr(obj, "__dict__", {}):
            raise ExpressionRefused(f"the attribute .{name} of a {type(obj).__name__} is not one of its "
                                    "entries and is not allowed")
        return getattr(obj, name)

    def _Call(self, node, depth):
        if isinstance(node.func, ast.Attribute):
            obj = self.value(node.func.value, depth)
            if not isinstance(obj, self.namespaces):
                return self.method(obj, node.func.attr, *self.arguments(node, depth))
            func = self.member(obj, node.func.attr)
        else:
            func = self.value(node.func, depth)
        call = self.functions.get(id(func))
        if call is None:
            raise ExpressionRefused(f"calling {_describe(func)} is not allowed")
        args, kwargs = self.arguments(node, depth)
        args = [self.passed(a) for a in args]
        kwargs = {k: self.passed(v) for k, v in kwargs.items()}
        return call(*args, **kwargs)

    def passed(self, arg):
        """An argument: a function only if it may be called (map, filter, a key=), as it may be called."""
        if not callable(arg):
            return arg
        if id(arg) not in self.functions:
            raise ExpressionRefused(f"passing {_describe(arg)} to a function is not allowed")
        return self.functions[id(arg)]

    def arguments(self, node, depth):
        if any(k.arg is None for k in node.keywords):
            raise ExpressionRefused("** unpacking is not allowed")
        return self.values(node.args, depth), {k.arg: self.value(k.value, depth) for k in node.keywords}

    def method(self, obj, name, args, kwargs):
        allowed = next((m for t, m in METHODS.items() if isinstance(obj, t)), frozenset())
        if not self.methods or name not in allowed or name.startswith("_"):
            raise ExpressionRefused(f"the attribute .{name} of a {type(obj).__name__} is not allowed"
                                    + (f" (its methods allowed: {', '.join(sorted(allowed))})"
                                       if allowed and self.methods else ""))
        if any(callable(a) for a in (*args, *kwargs.values())):
            raise ExpressionRefused(f"passing a function to .{name}() is not allowed")
        if isinstance(obj, str) and name == "join" and args:
            args = [list(args[0]), *args[1:]]  # an iterator, read once: checked, then joined
        if isinstance(obj, str) and name in ("replace", "join"):
            _check_text_method(obj, name, args)
        return getattr(obj, name)(*args, **kwargs)

    def _BinOp(self, node, depth):
        op = _OPERATORS.get(type(node.op))
        if op is None:
            raise ExpressionRefused(f"{_WHAT.get(type(node.op), type(node.op).__name__)} is not allowed")
        left, right = self.value(node.left, depth), self.value(node.right, depth)
        _check_size(type(node.op), left, right)
        return op(left, right)

    def _UnaryOp(self, node, depth):
        return _UNARY[type(node.op)](self.value(node.operand, depth))

    def _BoolOp(self, node, depth):
        is_and = isinstance(node.op, ast.And)
        result = None
        for part in node.values:
            result = self.value(part, depth)
            if bool(result) != is_and:
                return result
        return result

    def _Compare(self, node, depth):
        left = self.value(node.left, depth)
        for op, right_node in zip(node.ops, node.comparators):
            right = self.value(right_node, depth)
            if not _COMPARE[type(op)](left, right):
                return False
            left = right
        return True

    def _IfExp(self, node, depth):
        return self.value(node.body if self.value(node.test, depth) else node.orelse, depth)

    def _Subscript(self, node, depth):
        return self.value(node.value, depth)[self.value(node.slice, depth)]

    def _Slice(self, node, depth):
        return slice(*(None if n is None else self.value(n, depth) for n in (node.lower, node.upper, node.step)))

    def _Tuple(self, node, depth):
        return tuple(self.values(node.elts, depth))

    def _List(self, node, depth):
        return self.values(node.elts, depth)

    def _Set(self, node, depth):
        return set(self.values(node.elts, depth))

    def _Dict(self, node, depth):
        if any(k is None for k in node.keys):
            raise ExpressionRefused("** unpacking is not allowed")
        return dict(zip(self.values(node.keys, depth), self.values(node.values, depth)))

    def _JoinedStr(self, node, depth):
        return "".join(str(self.value(v, depth)) for v in node.values)

    def _FormattedValue(self, node, depth):
        value = self.value(node.value, depth)
        if node.conversion != -1:  # !s, !r, !a
            value = {115: str, 114: repr, 97: ascii}[node.conversion](value)
        spec = "" if node.format_spec is None else self.value(node.format_spec, depth)
        if any(int(n) > MAX_WIDTH for n in re.findall(r"\d+", spec)):
            raise ExpressionRefused(f"the format {spec!r} is wider than {MAX_WIDTH}")
        return format(value, spec)


def check_weight(value) -> None:
    """Refuse ``value`` if it holds more than MAX_ITEMS items and characters, each occurrence counted."""
    count, todo = 0, [value]
    while todo:
        v = todo.pop()
        if isinstance(v, str):
            count += len(v)
        elif isinstance(v, (list, tuple, set, frozenset)):
            count += 1
            todo.extend(v)
        elif isinstance(v, dict):
            count += 1
            todo.extend(dict.keys(v))
            todo.extend(dict.values(v))
        else:
            count += 1
        if count > MAX_ITEMS:
            raise ExpressionRefused(f"a value of more than {MAX_ITEMS} items and characters (nested lists, "
                                    "tuples and dicts counted through) is not allowed")


def _describe(obj) -> str:
    name = getattr(obj, "__name__", None)
    return f"{name!r}" if isinstance(name, str) else f"a {type(obj).__name__}"


def _length(obj) -> int | None:
    return len(obj) if isinstance(obj, (str, list, tuple)) else None


def _check_size(op, left, right) -> None:
    """Refuse what would build a value beyond MAX_ITEMS / MAX_INT_BITS before it is built."""
    ints = isinstance(left, int) and isinstance(right, int)
    if op is ast.Pow and ints and right > 0 and abs(left) > 1:
        if right * math.log2(abs(left)) > MAX_INT_BITS:
            raise ExpressionRefused(f"{left} ** {right} has more than {MAX_INT_BITS} bits")
    elif op is ast.LShift and ints and right > 0 and left.bit_length() + right > MAX_INT_BITS:
        raise ExpressionRefused(f"{left} << {right} has more than {MAX_INT_BITS} bits")
    elif op is ast.Mult and ints and left.bit_length() + right.bit_length() > MAX_INT_BITS:
        raise ExpressionRefused(f"a product of more than {MAX_INT_BITS} bits")
    elif op is ast.Mult:
        seq, n = (left, right) if isinstance(right, int) else (right, left)
        if isinstance(n, int) and _length(seq) is not None and _length(seq) * n > MAX_ITEMS:
            raise ExpressionRefused(f"a repetition of more than {MAX_ITEMS} items")
    elif op is ast.Add and _length(left) is not None and _length(right) is not None:
        if _length(left) + _length(right) > MAX_ITEMS:
            raise ExpressionRefused(f"a concatenation of more than {MAX_ITEMS} items")
    elif op is ast.Mod and isinstance(left, str):
        for width in _WIDTHS.finditer(left):
            if "*" in width.group(0) or any(g and int(g) > MAX_WIDTH for g in width.groups()):
                raise ExpressionRefused(f"the format {width.group(0)!r} is wider than {MAX_WIDTH} (or uses *)")


def _check_text_method(text: str, name: str, args) -> None:
    if name == "join":
        parts = args[0] if args else []
        size = len(text) * max(len(parts) - 1, 0) + sum(len(p) for p in parts if isinstance(p, str))
    else:
        old, new = (list(args) + [None, None])[:2]
        if not isinstance(old, str) or not isinstance(new, str):
            return
        count = text.count(old) if old else len(text) + 1
        size = len(text) + count * (len(new) - len(old))
    if size > MAX_ITEMS:
        raise ExpressionRefused(f".{name}() would build a text of more than {MAX_ITEMS} characters")

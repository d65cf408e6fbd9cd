"""Safe compiler for parameterised reward forms ``R(s, a | psi)``.

A reward form is a short program in a tiny, whitelisted subset of Python expressions::

    band = max(0, abs(zone_air_temperature - temperature_setpoint) - 0.8)
    -(4.0 * band ** 2) - 2.0 * hvac_power / max(it_power, 1)

Allowed: numeric constants; bare names of the family's observations, actions, plant metrics, psi
parameters, SLA constants (``temperature_band``, ``humidity_band``) and ``pi``; names assigned earlier in
the same program; ``+ - * / // % **``, unary ``- +``; comparisons (chained too, giving 0/1);
``and``/``or``/``not``; ``x if cond else y``; calls to ``abs``, ``min``, ``max`` (elementwise, 2+ arguments),
``clip(x, lo, hi)``, ``exp`` and ``sqrt``. Statements are single-name assignments and one final expression
(``reward = ...`` as the last statement is accepted too).

Everything else -- imports, attribute access, subscripts, dunders, lambdas, comprehensions, strings, calls
to anything not in the whitelist, unknown names, function definitions -- is refused with a
:class:`RewardCompileError` naming the construct and its line/column. The compiled form is a vectorised
numpy callable with the plant's ``reward_fn(obs, action, metrics, psi)`` signature (dicts of arrays in
physical units, one entry per env). It is probed at compile time on random in-bounds inputs and refuses
expressions that produce non-finite values; at run time a non-finite output raises
:class:`RewardRuntimeError`. Compiled rewards pickle as their source (they are recompiled on unpickling),
so they travel to worker processes and Ray tasks.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Mapping
from typing import Any, cast

import numpy as np

from plant.spec import METRICS, FamilySpec, get_family

MAX_SOURCE_CHARS = 4000
MAX_NODES = 600
MAX_DEPTH = 40
MAX_LITERAL = 1e12  # |constant| bound: larger literals are typos or overflow probes, never a reward weight

Array = np.ndarray
Env = Mapping[str, Array]


class RewardCompileError(ValueError):
    """The reward source is not in the whitelisted language (or is not finite on probe inputs)."""


class RewardRuntimeError(FloatingPointError):
    """A compiled reward produced a non-finite value at run time."""


def _where(node: ast.AST) -> str:
    line = getattr(node, "lineno", None)
    col = getattr(node, "col_offset", None)
    return f"line {line}, col {(col or 0) + 1}" if line is not None else "top level"


def _fail(node: ast.AST, what: str) -> RewardCompileError:
    return RewardCompileError(f"{_where(node)}: {what}")


_BINOPS: dict[type, Callable[[Array, Array], Array]] = {
    ast.Add: np.add,
    ast.Sub: np.subtract,
    ast.Mult: np.multiply,
    ast.Div: np.true_divide,
    ast.FloorDiv: np.floor_divide,
    ast.Mod: np.mod,
    ast.Pow: np.power,
}
_CMPOPS: dict[type, Callable[[Array, Array], Array]] = {
    ast.Lt: np.less,
    ast.LtE: np.less_equal,
    ast.Gt: np.greater,
    ast.GtE: np.greater_equal,
    ast.Eq: np.equal,
    ast.NotEq: np.not_equal,
}


def _nary(fn: Callable[[Array, Array], Array]) -> Callable[..., Array]:
    def f(*xs: Array) -> Array:
        out = xs[0]
        for x in xs[1:]:
            out = fn(out, x)
        return out

    return f


# name -> (callable, min args, max args)
_FUNCS: dict[str, tuple[Callable[..., Array], int, int]] = {
    "abs": (np.abs, 1, 1),
    "min": (_nary(np.minimum), 2, 16),
    "max": (_nary(np.maximum), 2, 16),
    "clip": (lambda x, lo, hi: np.minimum(np.maximum(x, lo), hi), 3, 3),
    "exp": (np.exp, 1, 1),
    "sqrt": (np.sqrt, 1, 1),
}
_CONSTANTS = {"pi": math.pi}

# Where each bare name is looked up. Metrics win over observations of the same name (they are the
# post-step values either way); psi and SLA constants come from the spec.
_SOURCES = ("metrics", "action", "obs", "psi", "sla")

_Node = Callable[[Mapping[str, Env]], Array]


def _constant(v: float) -> _Node:
    c = cast(Array, np.float64(v))  # a numpy scalar broadcasts like a 0-d array
    return lambda env: c


def _lookup(src: str, name: str) -> _Node:
    return lambda env: env[src][name]


class _Compiler:
    def __init__(self, names: Mapping[str, str]) -> None:
        self.names = dict(names)  # bare name -> source ("metrics", "obs", ...)
        self.locals: set[str] = set()
        self.used: dict[str, str] = {}
        self.count = 0

    # expressions ----------------------------------------------------------------------------------------
    def expr(self, node: ast.AST, depth: int = 0) -> _Node:
        self.count += 1
        if self.count > MAX_NODES:
            raise _fail(node, f"expression too large (more than {MAX_NODES} syntax nodes)")
        if depth > MAX_DEPTH:
            raise _fail(node, f"expression nested too deeply (more than {MAX_DEPTH} levels)")
        d = depth + 1
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise _fail(node, f"constant {v!r} is not allowed (only int and float numbers)")
            if not -MAX_LITERAL <= v <= MAX_LITERAL:  # int/float comparison is exact: no OverflowError
                shown = f"{v!r}" if len(str(v)) <= 24 else f"{str(v)[:12]}... ({len(str(v))} digits)"
                raise _fail(node, f"constant {shown} is not finite or exceeds {MAX_LITERAL:g} in magnitude")
            return _constant(float(v))
        if isinstance(node, ast.Name):
            return self.name(node)
        if isinstance(node, ast.BinOp):
            op = _BINOPS.get(type(node.op))
            if op is None:
                raise _fail(node, f"operator {type(node.op).__name__} is not allowed")
            left, right = self.expr(node.left, d), self.expr(node.right, d)
            binop = op
            return lambda env: binop(left(env), right(env))
        if isinstance(node, ast.UnaryOp):
            operand = self.expr(node.operand, d)
            if isinstance(node.op, ast.USub):
                return lambda env: np.negative(operand(env))
            if isinstance(node.op, ast.UAdd):
                return operand
            if isinstance(node.op, ast.Not):
                return lambda env: np.logical_not(operand(env)).astype(np.float64)
            raise _fail(node, f"unary operator {type(node.op).__name__} is not allowed")
        if isinstance(node, ast.Compare):
            left = self.expr(node.left, d)
            ops = []
            for op_node, comp in zip(node.ops, node.comparators, strict=True):
                op = _CMPOPS.get(type(op_node))
                if op is None:
                    raise _fail(node, f"comparison {type(op_node).__name__} is not allowed")
                ops.append((op, self.expr(comp, d)))

            def cmp(env: Mapping[str, Env]) -> Array:
                a = left(env)
                res: Array | None = None
                for op, f in ops:
                    b = f(env)
                    r = op(a, b)
                    res = r if res is None else np.logical_and(res, r)
                    a = b
                return np.asarray(res, dtype=np.float64)

            return cmp
        if isinstance(node, ast.BoolOp):
            parts = [self.expr(v, d) for v in node.values]
            fn = np.logical_and if isinstance(node.op, ast.And) else np.logical_or

            def boolop(env: Mapping[str, Env]) -> Array:
                out = parts[0](env) != 0
                for p in parts[1:]:
                    out = fn(out, p(env) != 0)
                return np.asarray(out, dtype=np.float64)

            return boolop
        if isinstance(node, ast.IfExp):
            test, body, orelse = self.expr(node.test, d), self.expr(node.body, d), self.expr(node.orelse, d)
            return lambda env: np.where(test(env) != 0, body(env), orelse(env))
        if isinstance(node, ast.Call):
            return self.call(node, d)
        raise _fail(node, self.describe(node))

    def name(self, node: ast.Name) -> _Node:
        n = node.id
        if n.startswith("__") or n.endswith("__"):
            raise _fail(node, f"dunder name {n!r} is not allowed")
        if n in self.locals:
            return _lookup("local", n)
        if n in self.names:
            src = self.names[n]
            self.used[n] = src
            return _lookup(src, n)
        if n in _CONSTANTS:
            return _constant(_CONSTANTS[n])
        if n in _FUNCS:
            raise _fail(node, f"function {n!r} must be called, not used as a value")
        raise _fail(
            node,
            f"unknown name {n!r}; known names are {sorted(self.names)} plus constants {sorted(_CONSTANTS)}",
        )

    def call(self, node: ast.Call, d: int) -> _Node:
        if not isinstance(node.func, ast.Name):
            if isinstance(node.func, ast.Attribute):
                what = f"attribute call '.{node.func.attr}()'"
            else:
                what = f"indirect call (of a {self.describe(node.func).replace(' is not allowed', '')})"
            raise _fail(node, f"{what} is not allowed; only {sorted(_FUNCS)} may be called")
        # refuse forbidden arguments (lambdas, comprehensions, ...) by name even inside a refused call
        for a in node.args:
            if isinstance(a, (ast.Lambda, ast.ListComp, ast.SetComp, ast.DictComp, ast.GeneratorExp)):
                raise _fail(a, self.describe(a))
        fname = node.func.id
        if fname not in _FUNCS:
            raise _fail(node, f"call to {fname!r} is not allowed; only {sorted(_FUNCS)} may be called")
        if node.keywords:
            raise _fail(node, f"keyword arguments to {fname!r} are not allowed")
        fn, lo, hi = _FUNCS[fname]
        for a in node.args:
            if isinstance(a, ast.Starred):
                raise _fail(a, f"starred argument to {fname!r} is not allowed")
        if not lo <= len(node.args) <= hi:
            want = str(lo) if lo == hi else f"{lo}..{hi}"
            raise _fail(node, f"{fname}() takes {want} arguments, got {len(node.args)}")
        args = [self.expr(a, d) for a in node.args]
        return lambda env: fn(*[a(env) for a in args])

    @staticmethod
    def describe(node: ast.AST) -> str:
        kinds = {
            ast.Attribute: "attribute access",
            ast.Subscript: "subscript",
            ast.Lambda: "lambda",
            ast.ListComp: "list comprehension",
            ast.SetComp: "set comprehension",
            ast.DictComp: "dict comprehension",
            ast.GeneratorExp: "generator expression",
            ast.List: "list literal",
            ast.Tuple: "tuple literal",
            ast.Dict: "dict literal",
            ast.Set: "set literal",
            ast.JoinedStr: "f-string",
            ast.NamedExpr: "walrus assignment",
            ast.Await: "await",
            ast.Yield: "yield",
            ast.YieldFrom: "yield",
            ast.Starred: "starred expression",
        }
        for k, v in kinds.items():
            if isinstance(node, k):
                if isinstance(node, ast.Attribute):
                    return f"attribute access '.{node.attr}' is not allowed"
                return f"{v} is not allowed"
        return f"{type(node).__name__} is not allowed"

    # statements -----------------------------------------------------------------------------------------
    def program(self, tree: ast.Module) -> _Node:
        if not tree.body:
            raise RewardCompileError("line 1, col 1: empty reward: the program needs a final expression")
        steps: list[tuple[str, _Node]] = []
        final: _Node | None = None
        for i, stmt in enumerate(tree.body):
            last = i == len(tree.body) - 1
            if isinstance(stmt, ast.Expr) and last:
                final = self.expr(stmt.value)
            elif isinstance(stmt, ast.Assign):
                if len(stmt.targets) != 1 or not isinstance(stmt.targets[0], ast.Name):
                    raise _fail(stmt, "only single-name assignments 'name = expression' are allowed")
                tgt = stmt.targets[0].id
                if tgt.startswith("__") or tgt.endswith("__"):
                    raise _fail(stmt, f"dunder name {tgt!r} is not allowed")
                if tgt in self.names or tgt in _FUNCS or tgt in _CONSTANTS:
                    raise _fail(stmt, f"assignment to {tgt!r} would shadow a built-in name")
                value = self.expr(stmt.value)
                if last:
                    if tgt != "reward":
                        raise _fail(stmt, "the last statement must be an expression or 'reward = ...'")
                    final = value
                else:
                    steps.append((tgt, value))
                    self.locals.add(tgt)
            elif isinstance(stmt, ast.Expr):
                raise _fail(stmt, "a bare expression is only allowed as the last statement")
            else:
                raise _fail(stmt, self.describe_stmt(stmt))
        assert final is not None

        def run(env: Mapping[str, Env]) -> Array:
            local: dict[str, Array] = {}
            scope = dict(env)
            scope["local"] = local
            for name, f in steps:
                local[name] = f(scope)
            return final(scope)

        return run

    @staticmethod
    def describe_stmt(stmt: ast.stmt) -> str:
        kinds = {
            ast.Import: "import",
            ast.ImportFrom: "import",
            ast.FunctionDef: "function definition",
            ast.AsyncFunctionDef: "function definition",
            ast.ClassDef: "class definition",
            ast.Return: "return (write the final expression instead)",
            ast.For: "for loop",
            ast.While: "while loop",
            ast.If: "if statement (use 'x if cond else y')",
            ast.With: "with statement",
            ast.Try: "try statement",
            ast.Global: "global statement",
            ast.Nonlocal: "nonlocal statement",
            ast.Delete: "del statement",
            ast.AugAssign: "augmented assignment",
            ast.AnnAssign: "annotated assignment",
            ast.Raise: "raise",
            ast.Assert: "assert",
        }
        for k, v in kinds.items():
            if isinstance(stmt, k):
                return f"{v} is not allowed"
        return f"statement {type(stmt).__name__} is not allowed"


def reward_names(family: FamilySpec) -> dict[str, str]:
    """Every bare name a reward form of ``family`` may use, mapped to where its value comes from."""
    names: dict[str, str] = {}
    for src in reversed(_SOURCES):  # later (higher-priority) sources overwrite
        if src == "metrics":
            keys = list(METRICS)
        elif src == "action":
            keys = family.action_names
        elif src == "obs":
            keys = family.obs_names
        elif src == "psi":
            keys = family.psi_names
        else:
            keys = list(family.sla)
        for k in keys:
            names[k] = src
    return names


def _probe_inputs(family: FamilySpec, n: int, seed: int) -> dict[str, Env]:
    rng = np.random.default_rng(seed)

    def u(lo: float, hi: float) -> Array:
        return rng.uniform(lo, hi, size=n)

    obs = {v.name: u(v.low, v.high) for v in family.observations}
    action = {v.name: u(v.low, v.high) for v in family.actions}
    psi = {v.name: u(v.low, v.high) for v in family.psi}
    obs_bounds = {v.name: (v.low, v.high) for v in (*family.observations,)}
    metrics: dict[str, Array] = {}
    for m, unit in METRICS.items():
        if m in obs_bounds:
            metrics[m] = u(*obs_bounds[m])
        elif m == "pue":
            metrics[m] = u(1.0, 2.0)
        elif m == "it_power":
            metrics[m] = u(20.0, 250.0)
        elif m == "it_energy":
            metrics[m] = u(5.0, 60.0)
        elif unit in ("C", "%RH"):
            metrics[m] = u(0.0, 5.0) if "violation" in m or "error" in m else u(5.0, 40.0)
        else:
            metrics[m] = u(0.0, 100.0)
    sla = {k: np.full(n, float(v)) for k, v in family.sla.items()}
    return {"obs": obs, "action": action, "metrics": metrics, "psi": psi, "sla": sla}


class CompiledReward:
    """A compiled reward form: ``reward(obs, action, metrics, psi) -> ndarray(n)`` (float64)."""

    def __init__(self, source: str, family: str | FamilySpec) -> None:
        self.family = family if isinstance(family, FamilySpec) else get_family(family)
        self.source = source
        self._fn, self.names_used = _compile(source, self.family)
        self._sla = {k: float(v) for k, v in self.family.sla.items()}

    def __call__(
        self,
        obs: Mapping[str, Array],
        action: Mapping[str, Array],
        metrics: Mapping[str, Array],
        psi: Mapping[str, Array],
    ) -> Array:
        n = _batch_size(obs, action, metrics, psi)
        env = {
            "obs": obs,
            "action": action,
            "metrics": metrics,
            "psi": psi,
            "sla": {k: np.full(n, v) for k, v in self._sla.items()},
        }
        with np.errstate(all="ignore"):
            out = np.broadcast_to(np.asarray(self._fn(env), dtype=np.float64), (n,)).copy()
        if not np.all(np.isfinite(out)):
            bad = int(np.flatnonzero(~np.isfinite(out))[0])
            raise RewardRuntimeError(
                f"reward form produced a non-finite value {out[bad]} at env {bad}: {self.source!r}"
            )
        return out

    def __getstate__(self) -> dict[str, Any]:
        return {"source": self.source, "family": self.family.name}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["source"], state["family"])  # type: ignore[misc]

    def __repr__(self) -> str:
        return f"CompiledReward(family={self.family.name!r}, source={self.source!r})"


def _batch_size(*dicts: Mapping[str, Array]) -> int:
    for d in dicts:
        for v in d.values():
            a = np.asarray(v)
            if a.ndim:
                return int(a.shape[0])
    return 1


def _compile(source: str, family: FamilySpec) -> tuple[Callable[[Mapping[str, Env]], Array], dict[str, str]]:
    if not isinstance(source, str):
        raise RewardCompileError(f"top level: reward source must be a string, got {type(source).__name__}")
    if len(source) > MAX_SOURCE_CHARS:
        raise RewardCompileError(f"top level: reward source longer than {MAX_SOURCE_CHARS} characters")
    try:
        tree = ast.parse(source, mode="exec")
    except SyntaxError as exc:
        raise RewardCompileError(f"line {exc.lineno}, col {exc.offset}: syntax error: {exc.msg}") from None
    except (RecursionError, MemoryError):  # CPython's parser on e.g. 3,000 nested unary minus signs
        raise RewardCompileError(
            f"top level: expression nested too deeply (more than {MAX_DEPTH} levels)"
        ) from None
    comp = _Compiler(reward_names(family))
    fn = comp.program(tree)
    return fn, dict(comp.used)


# Whatever the source, compiling it raises only RewardCompileError: these are the other errors a hostile
# or broken source could provoke inside the parser or numpy, turned into a refusal.
_LEAKS = (RecursionError, MemoryError, ArithmeticError, ValueError, TypeError)


def compile_reward(source: str, family: str | FamilySpec, probe: int = 256, seed: int = 0) -> CompiledReward:
    """Compile ``source`` for ``family``; probe it on ``probe`` random in-bounds inputs and refuse it if any
    output is not finite or if the value does not depend on any state/action (a constant reward)."""
    try:
        r = CompiledReward(source, family)
    except RewardCompileError:
        raise
    except _LEAKS as exc:
        raise RewardCompileError(f"top level: cannot compile ({type(exc).__name__}: {exc})") from None
    if probe:
        env = _probe_inputs(r.family, probe, seed)
        try:
            out = r(env["obs"], env["action"], env["metrics"], env["psi"])
        except RewardRuntimeError as exc:
            raise RewardCompileError(
                f"top level: reward is not finite on in-bounds probe inputs ({exc})"
            ) from None
        except _LEAKS as exc:
            raise RewardCompileError(
                f"top level: reward fails on in-bounds probe inputs ({type(exc).__name__}: {exc})"
            ) from None
        if not set(r.names_used.values()) - {"psi", "sla"} or np.ptp(out) == 0.0:
            raise RewardCompileError(
                "top level: reward does not depend on any observation, action or metric (it is constant)"
            )
    return r

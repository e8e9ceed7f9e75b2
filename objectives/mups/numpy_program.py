"""Compiled numpy programs: the simulator's fast path for the shared numpy formulas.

The loop evaluates two formulas for P candidates at every step: the knee command (spring and
motor clip, per physics step) and the controller (per control step). Each is a few dozen numpy
calls on (P,) arrays, so numpy's per-call overhead (allocation, scalar conversion, dispatch) is
most of their cost. The formulas stay written once, in formulas/spring.py, policy.py and sim.py, for numpy
and torch alike; here they are *traced*: called once with Symbol inputs that record every ufunc
call (through __array_ufunc__), then replayed as straight-line code that calls the same ufuncs
with the same operands in the same order into preallocated buffers (out=), reading the batch's
live views directly. The results are therefore bit-identical to calling the formula (checked on
every compile, by replaying and comparing every buffer with the traced values). Calls whose
inputs depend on the design only (c = l1 + l4, l2², ...) run once per rollout (prepare()),
repeated calls on the same operands run once (as do the parts of an ``np.stack`` / ``np.concatenate``
that depend on the design only: written into their slots in ``prepare()``), and calls that return an operand bit for bit are
dropped (x·1.0, x/1.0, a clip of an already clipped value; a comparison times 1.0 becomes the
comparison written into a float64 buffer). A formula that does something the tracer does not
model (data-dependent Python control flow, reductions, fancy indexing, ...) makes tracing fail,
and it is then called as before, once per step, with plain arrays, and a warning is logged.

Public API: :func:`compile_formula` (trace + compile, None where it cannot), :class:`Program`
(``prepare()`` once per rollout, ``run()`` per call) and :class:`Symbol` (the traced array type).
The tracer serves the simulator's Python loop (``objective.sim.compiled: false``, or a policy without a
compiled kernel); the compiled loop in MuJoCo's threads (:mod:`compiled`) does not use it. No setting
switches it off: a formula it cannot trace is called per step. The numpy
subset a compiled formula must keep to is written down in :mod:`arraymath`. Measured gain (``python
-m mups_tools.bench``, evaluate of 16 designs, 1 thread): see docs/engine_room.md, "Compiled numpy programs". Numbers on one evaluate of
16 designs: the knee command is 33 numpy calls per physics step, the reference policy 124 per control
step (the learned one 52 with its matmuls: ``acceleration.compiled_step``), ~0.3 µs each; the rollout's
~25 000 calls are most of what evaluate adds to mj_step.
"""
from __future__ import annotations

import dataclasses
import logging

import numpy as np

_LOG = logging.getLogger(__name__)


class _TraceError(Exception):
    """The traced function did something the compiled program cannot replay exactly."""


_SCALARS = (bool, int, float, np.bool_, np.integer, np.floating)
_KEYWORD_OUT = (np.maximum, np.minimum)  # numpy 2.4 deprecates (and slows down) their positional out
_COMPARISONS = (np.greater, np.greater_equal, np.less, np.less_equal, np.equal, np.not_equal)


class Symbol:
    """A traced array: an input or the result of one numpy call; `value` holds its actual value."""

    __slots__ = ("tracer", "idx", "value", "stage")

    def __init__(self, tracer, idx, value, stage):
        self.tracer, self.idx, self.value, self.stage = tracer, idx, value, stage

    shape = property(lambda self: self.value.shape)
    ndim = property(lambda self: self.value.ndim)
    dtype = property(lambda self: self.value.dtype)
    size = property(lambda self: self.value.size)

    def __len__(self):
        return len(self.value)

    def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):
        if method != "__call__" or kwargs or ufunc.nout != 1:
            raise _TraceError(f"np.{ufunc.__name__}.{method} with {sorted(kwargs)}")
        return self.tracer.ufunc(ufunc, inputs)

    def __array_function__(self, func, types, args, kwargs):
        if func is np.stack:
            return self.tracer.stack(*args, **kwargs)
        if func is np.concatenate:
            return self.tracer.concatenate(*args, **kwargs)
        if func is np.where:
            return self.tracer.where(*args, **kwargs)
        raise _TraceError(f"np.{func.__name__}")

    def __getitem__(self, key):
        return self.tracer.view(self, key)

    def __bool__(self):
        raise _TraceError("truth value of a traced array (data-dependent control flow)")

    def __array__(self, *args, **kwargs):
        raise _TraceError("conversion of a traced array to a plain array")

    def __iter__(self):
        raise _TraceError("iteration over a traced array")

    __hash__ = object.__hash__

    def _op(ufunc, reflected=False):
        if reflected:
            return lambda self, other: self.tracer.ufunc(ufunc, (other, self))
        return lambda self, other: self.tracer.ufunc(ufunc, (self, other))

    __add__, __radd__ = _op(np.add), _op(np.add, True)
    __sub__, __rsub__ = _op(np.subtract), _op(np.subtract, True)
    __mul__, __rmul__ = _op(np.multiply), _op(np.multiply, True)
    __truediv__, __rtruediv__ = _op(np.true_divide), _op(np.true_divide, True)
    __lt__, __le__, __gt__, __ge__ = _op(np.less), _op(np.less_equal), _op(np.greater), _op(np.greater_equal)
    __eq__, __ne__ = _op(np.equal), _op(np.not_equal)
    __and__, __or__ = _op(np.bitwise_and), _op(np.bitwise_or)
    __matmul__, __rmatmul__ = _op(np.matmul), _op(np.matmul, True)
    del _op

    def __neg__(self):
        return self.tracer.ufunc(np.negative, (self,))

    def __abs__(self):
        return self.tracer.ufunc(np.absolute, (self,))

    def __invert__(self):
        return self.tracer.ufunc(np.invert, (self,))


class _Tracer:
    """Records the numpy calls of one function call on Symbol inputs (nodes in call order). Each
    node's key (call, operands by node index, constants by value) serves both to reuse a repeated
    call and as the trace's signature: equal key sequences compile to the same program."""

    def __init__(self):
        self.nodes: list[tuple] = []  # (kind, payload, value, stage)
        self.keys: list = []
        self._cse: dict = {}

    def _new(self, kind, payload, value, stage, key) -> Symbol:
        sym = Symbol(self, len(self.nodes), value, stage)
        self.nodes.append((kind, payload, value, stage))
        self.keys.append(key)
        self._cse[key] = sym
        return sym

    def input(self, array: np.ndarray, stage: int) -> Symbol:
        return self._new("input", array, array, stage, ("input", id(array), stage))

    def _operands(self, inputs):
        """(operands, key parts, values, stage) of a call's arguments: Symbol or constants."""
        args, key, vals, stage = [], [], [], 0
        for a in inputs:
            if type(a) is Symbol:
                if a.tracer is not self:
                    raise _TraceError("a traced array of another trace")
                key.append(a.idx)
                vals.append(a.value)
                stage = max(stage, a.stage)
            elif type(a) is float:
                key.append(("f", a.hex()))
                vals.append(a)
            elif isinstance(a, _SCALARS):
                key.append((type(a).__name__, repr(a)))
                vals.append(a)
            elif isinstance(a, np.ndarray):
                a = a.copy()
                key.append(("a", a.dtype.str, a.shape, a.tobytes()))
                vals.append(a)
            else:
                raise _TraceError(f"operand of type {type(a).__name__}")
            args.append(a)
        return args, tuple(key), vals, stage

    def ufunc(self, ufunc, inputs) -> Symbol:
        # fast path for the usual operands (traced arrays and Python floats); else the general one
        key, vals, stage = [ufunc], [], 0
        for a in inputs:
            t = type(a)
            if t is Symbol and a.tracer is self:
                key.append(a.idx)
                vals.append(a.value)
                if a.stage > stage:
                    stage = a.stage
            elif t is float:
                key.append(("f", a.hex()))
                vals.append(a)
            else:
                args, key, vals, stage = self._operands(inputs)
                key = (ufunc,) + key
                break
        else:
            args, key = list(inputs), tuple(key)
        hit = self._cse.get(key)
        if hit is not None:
            return hit
        if len(args) == 2:
            same = self._identity(ufunc, args)
            if same is not None:
                self._cse[key] = same
                return same
        value = ufunc(*vals)  # the caller holds np.errstate(all="ignore")
        if not isinstance(value, np.ndarray):
            raise _TraceError(f"np.{ufunc.__name__} gave a scalar")
        if ufunc is np.multiply:  # bool comparison * 1.0: the comparison writes 1.0 / 0.0 into a float64 buffer
            for b, one in ((args[0], args[1]), (args[1], args[0])):
                if type(b) is Symbol and type(one) is float and one == 1.0 and value.dtype == np.float64 \
                        and b.value.dtype == np.bool_ and b.value.shape == value.shape:
                    kind, payload = self.nodes[b.idx][:2]
                    if kind == "ufunc" and len(payload) == 2 and payload[0] in _COMPARISONS:
                        return self._new("ufunc", (payload[0], payload[1], value.dtype), value, b.stage, key)
        return self._new("ufunc", (ufunc, args), value, stage, key)

    def _identity(self, ufunc, args) -> Symbol | None:
        """The operand that a call returns unchanged, bit for bit (IEEE 754), or None:
        x·1.0, 1.0·x and x/1.0 on float64 x; max(max(x, a), a), min(min(x, b), b); and the second of
        two equal clips, max(min(max(x, a'), b), a) with a' >= a, b >= a and min(max(min(x, b'), a), b)
        with b' <= b, a <= b (the value is already in range; np.maximum/minimum return a NaN operand)."""
        x, c = args
        if ufunc is np.multiply or ufunc is np.true_divide:
            for x, one in ((args[0], args[1]), (args[1], args[0])) if ufunc is np.multiply else ((x, c),):
                if type(x) is Symbol and type(one) is float and one == 1.0 and x.value.dtype == np.float64:
                    return x
            return None
        if (ufunc is not np.maximum and ufunc is not np.minimum) or type(x) is not Symbol or type(c) is not float \
                or x.value.dtype != np.float64:
            return None
        inner = self._bound(x)
        if inner is None:
            return None
        f, t, c1 = inner
        if f is ufunc and c1 == c:
            return x
        lo_side = ufunc is np.maximum  # max(S, a): is S >= a already?
        if f is (np.minimum if lo_side else np.maximum) and (c1 >= c if lo_side else c1 <= c):
            inner2 = self._bound(t)
            if inner2 is not None and inner2[0] is ufunc and (inner2[2] >= c if lo_side else inner2[2] <= c):
                return x
        return None

    def _bound(self, sym: Symbol):
        """(np.maximum | np.minimum, operand, float bound) if sym is such a call, else None."""
        kind, payload = self.nodes[sym.idx][:2]
        if kind != "ufunc" or len(payload) != 2 or payload[0] not in (np.maximum, np.minimum):
            return None
        t, c = payload[1]
        if type(t) is not Symbol or type(c) is not float:
            return None
        return payload[0], t, c

    def view(self, sym: Symbol, key) -> Symbol:
        parts = key if isinstance(key, tuple) else (key,)
        if not all(p is Ellipsis or p is None or isinstance(p, (int, slice)) for p in parts):
            raise _TraceError(f"indexing with {key!r} (only basic indexing is replayed)")
        ckey = ("view", sym.idx, repr(key))
        hit = self._cse.get(ckey)
        if hit is not None:
            return hit
        return self._new("view", (sym, key), sym.value[key], sym.stage, ckey)

    def stack(self, arrays, axis=0, out=None, **kwargs):
        return self._join("stack", np.stack, arrays, axis, out, kwargs)

    def concatenate(self, arrays, axis=0, out=None, **kwargs):
        return self._join("concatenate", np.concatenate, arrays, axis, out, kwargs)

    def _join(self, kind, func, arrays, axis, out, kwargs) -> Symbol:
        """np.stack / np.concatenate of traced arrays (and constants): one node, its parts copied in."""
        if out is not None or kwargs:
            raise _TraceError(f"np.{kind} with out/dtype/casting")
        args, key, vals, stage = self._operands(arrays)
        key = (kind, axis) + key
        hit = self._cse.get(key)
        if hit is not None:
            return hit
        return self._new(kind, (args, axis), func(vals, axis=axis), stage, key)

    def where(self, cond, x=None, y=None):
        if x is None or y is None:
            raise _TraceError("np.where with one argument")
        args, key, vals, stage = self._operands((cond, x, y))
        key = ("where",) + key
        hit = self._cse.get(key)
        if hit is not None:
            return hit
        return self._new("where", args, np.where(*vals), stage, key)


class Program:
    """A traced formula as two generated functions over preallocated buffers: `prepare()` for the
    calls that depend on the design (stage 1) and `run()` for the rest (stage 2)."""

    def __init__(self, signature, prepare, run, n_calls, source, env):
        self.signature, self.prepare, self.run, self.n_calls = signature, prepare, run, n_calls
        self.source, self.env = source, env  # the generated code and its objects, for inspection

    def __call__(self):
        self.run()


def _constant(c):
    """A call's constant operand as the replay passes it: Python scalars as 0-d arrays of the
    dtype numpy gives them (a 0-d array skips the per-call scalar conversion; the compile-time
    check below confirms the result is the same), arrays as private copies."""
    if isinstance(c, np.ndarray):
        return c.copy()
    return np.asarray(c)


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and \
        np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes()


def _trace(fn, inputs):
    """Call fn on Symbol versions of inputs [(array or dataclass of arrays, stage)]; returns tracer, result."""
    tracer = _Tracer()
    args = []
    for value, stage in inputs:
        if dataclasses.is_dataclass(value):  # e.g. sim.Observation: trace every field
            args.append(type(value)(*(tracer.input(getattr(value, f.name), stage) for f in dataclasses.fields(value))))
        else:
            args.append(tracer.input(value, stage))
    result = fn(*args)
    if not isinstance(result, Symbol) or result.tracer is not tracer:
        raise _TraceError("the result does not depend on the traced inputs")
    return tracer, result


def _compile(tracer: _Tracer, result: Symbol, out: np.ndarray, signature) -> Program:
    nodes = tracer.nodes
    live = [False] * len(nodes)
    uses = [0] * len(nodes)

    def operands(i):
        kind, payload = nodes[i][0], nodes[i][1]
        if kind == "ufunc":
            return payload[1]
        if kind == "view":
            return [payload[0]]
        if kind in ("stack", "concatenate"):
            return payload[0]
        if kind == "where":
            return payload
        return []

    stack = [result.idx]
    while stack:
        i = stack.pop()
        if live[i]:
            continue
        live[i] = True
        for a in operands(i):
            if isinstance(a, Symbol):
                uses[a.idx] += 1
                stack.append(a.idx)
    if nodes[result.idx][0] in ("input", "view"):
        raise _TraceError("the result is an input or a view of one")
    if result.shape != out.shape or result.dtype != out.dtype:
        raise _TraceError(f"result {result.dtype}{result.shape} does not fit the output {out.dtype}{out.shape}")

    names: dict[int, str] = {}
    env: dict[str, object] = {}

    def name(obj) -> str:
        if id(obj) not in names:
            names[id(obj)] = f"v{len(names)}"
            env[names[id(obj)]] = obj
        return names[id(obj)]

    buffers: dict[int, np.ndarray] = {}
    owned: set[int] = set()  # nodes whose buffer holds their value at the end (checked below)
    pinned: set[int] = set()  # stacks/concatenations with slots written once per rollout: never reused in place
    lines: dict[int, list[str]] = {1: [], 2: []}

    def arg(a) -> str:
        return name(buffers[a.idx]) if isinstance(a, Symbol) else name(_constant(a))

    for i, (kind, payload, value, stage) in enumerate(nodes):
        if not live[i]:
            continue
        if kind == "input":
            buffers[i] = payload
            continue
        if kind == "view":
            buffers[i] = buffers[payload[0].idx][payload[1]]
            continue
        if stage == 0:
            raise _TraceError("a call on constants only")
        if kind == "ufunc":
            ufunc, args = payload[:2]
            with np.errstate(all="ignore"):  # the replay's operands give the same result (dtype, bits)
                check = np.asarray(ufunc(*(a.value if isinstance(a, Symbol) else _constant(a) for a in args)))
            if len(payload) == 3:  # a comparison written into a float64 buffer
                check = check.astype(payload[2])
            if not _same_bits(check, value):
                raise _TraceError(f"np.{ufunc.__name__} with 0-d constants differs from the traced call")
        buf = out if i == result.idx else None
        if kind == "where":
            cond, x, y = payload
            if buf is None and isinstance(y, Symbol) and uses[y.idx] == 1 and y.idx in owned \
                    and y.idx not in pinned and y.shape == value.shape and y.dtype == value.dtype:
                buf = buffers[y.idx]  # y's only use: overwrite it in place
                owned.discard(y.idx)
                lines[stage].append(f"copyto({name(buf)}, {arg(x)}, where={arg(cond)})")
            else:
                buf = np.empty(value.shape, value.dtype) if buf is None else buf
                lines[stage].append(f"copyto({name(buf)}, {arg(y)})")
                lines[stage].append(f"copyto({name(buf)}, {arg(x)}, where={arg(cond)})")
        else:
            buf = np.empty(value.shape, value.dtype) if buf is None else buf
            if kind == "ufunc":
                out_arg = f"out={name(buf)}" if ufunc in _KEYWORD_OUT else name(buf)
                lines[stage].append(f"{name(ufunc)}({', '.join(arg(a) for a in args)}, {out_arg})")
            else:  # stack or concatenate: one copy per part, in prepare() for a part fixed per rollout
                arrays, axis = payload
                axis = axis % value.ndim
                start = 0
                for j, a in enumerate(arrays):
                    if kind == "stack":
                        slot = buf[(slice(None),) * axis + (j,)]
                    else:
                        width = np.shape(a.value if isinstance(a, Symbol) else a)[axis]
                        slot = buf[(slice(None),) * axis + (slice(start, start + width),)]
                        start += width
                    part_stage = a.stage if isinstance(a, Symbol) else 1
                    if i == result.idx:  # the output buffer is the caller's: write every part every call
                        part_stage = stage
                    if part_stage < stage:
                        pinned.add(i)
                    lines[max(part_stage, 1)].append(f"copyto({name(slot)}, {arg(a)})")
        buffers[i] = buf
        owned.add(i)
    env["copyto"] = np.copyto

    fns, sources = {}, {}
    for stage in (1, 2):
        body = "\n".join(f"        {line}" for line in lines[stage]) or "        pass"
        params = ", ".join(sorted(env))
        src = f"def make({params}):\n    def run():\n{body}\n    return run\n"
        sources[stage] = lines[stage]
        namespace: dict = {}
        exec(compile(src, f"<compiled stage {stage}>", "exec"), namespace)
        fns[stage] = namespace["make"](**env)
    prog = Program(signature, fns[1], fns[2], (len(lines[1]), len(lines[2])), sources, env)
    with np.errstate(all="ignore"):
        prog.prepare()
        prog.run()
    for i in owned:
        if not _same_bits(buffers[i], nodes[i][2]):
            raise _TraceError(f"replay of node {i} ({nodes[i][0]}) differs from the traced value")
    return prog


def compile_formula(fn, inputs, out: np.ndarray, cache: dict | None = None) -> Program | None:
    """Trace fn on inputs and compile it to write `out`; None where it cannot be replayed exactly.
    With a cache, a trace with a known signature reuses that program (same inputs, same calls)."""
    try:
        with np.errstate(all="ignore"):
            tracer, result = _trace(fn, inputs)
    except Exception as exc:  # whatever a traced function does that plain arrays allow but Symbol not
        _LOG.warning("formula %r is not compiled (it does something the tracer does not replay: %r); "
                     "it is called per step instead, with the same results, more slowly", fn, exc)
        return None
    signature = (tuple(tracer.keys), result.idx)
    if cache is not None and signature in cache:
        return cache[signature]
    try:
        prog = _compile(tracer, result, out, signature)
    except _TraceError as exc:
        _LOG.warning("formula %r is not compiled (%s); it is called per step instead, with the same results, "
                     "more slowly", fn, exc)
        return None
    except Exception as exc:  # a bug here must not stop a rollout: the plain call gives the same numbers
        _LOG.warning("compiling %r failed, called per step instead: %r", fn, exc)
        return None
    if cache is not None:
        if len(cache) > 8:
            cache.clear()
        cache[signature] = prog
    return prog

"""How a compiled loop calls a law compiled on its own: the law's bundles as raw pointers.

A law is compiled once as its own function, its *entry* (``manipctl.engine`` generates one
per law: the law's kernel inlined into a function of ``ARGS``), and the loop of a plant kind
is compiled once for every law: it calls the entry through its address, which a run passes
in ``Law.kind``. Editing a law then recompiles its entry (about a second), never the loop.

The entry's arguments are the fields of the law's bundles as data pointers (the nominal
plant's header, parameters and workspace among them), and their sizes as one tuple
(``ARGS``; ``SIGNATURE``): about thirty machine words, so that the indirect call costs
about what the inlined law did (the loop's median on the letter's 10 s run is the same
within the machine's noise; ``benchmarks/bench_turnaround.py``). ``call`` is the loop's side
(the bundles taken apart), ``bundles`` the entry's (put back together as C-contiguous arrays
over the loop's own buffers: the law reads and writes the loop's memory, as when inlined).
The call uses numba's own calling convention, so an exception raised in the law reaches the
caller as it would from an inlined law.

Imports: numba (its extension API) and ``kernels`` (bundles, jit). Used by the engine
modules ``manipctl.engine`` generates.
"""

from numba import carray, types
from numba.core import cgutils
from numba.extending import intrinsic

from .bundles import LawInput, LawOutput, Plant, Scratch
from .jit import kernel, routine

_F = types.CPointer(types.float64)
_I = types.CPointer(types.int64)

#: the entry's arguments: t, the data of every array of the bundles (LawInput's with the
#: nominal plant's header, parameters and workspace, the state s, LawOutput's, Scratch's
#: with the regressor buffer y, the gains), then n, m, k (the law's signals), the gain
#: rows, the scratch rows, the plant's header and parameter lengths, its workspace's shape
#: and the regressor's columns p
POINTERS = ("q", "dq", "qd", "dqd", "ddqd", "rho", "drho", "H0", "b0", "C0", "G0", "s",
            "tau", "ds", "signals", "v", "m", "g", "header", "params", "ws", "y")
#: the pointers to int64 data (the others are float64)
INT_POINTERS = ("header",)
SIZES = ("n", "n_state", "n_signals", "n_gains", "n_scratch", "n_header", "n_params",
         "ws_rows", "ws_cols", "n_regressor")
#: the sizes travel as one tuple: a call of more than 30 arguments is compiled by CPython
#: as a call with *args, which numba does not inline
ARGS = ("t", *POINTERS, "sizes")
_POINTER_TYPES = tuple(_I if name in INT_POINTERS else _F for name in POINTERS)
_SIZES_TYPE = types.UniTuple(types.int64, len(SIZES))
#: the entry's numba signature (what its generated module compiles it for)
SIGNATURE = types.void(types.float64, *_POINTER_TYPES, _SIZES_TYPE)


@intrinsic
def pointer(typingctx, array):
    """The data pointer of a contiguous float64 or int64 array."""
    if not (isinstance(array, types.Array) and array.dtype in (types.float64, types.int64)
            and array.layout == "C"):
        return None

    def codegen(context, builder, signature, args):
        return context.make_array(signature.args[0])(context, builder, args[0]).data

    return types.CPointer(array.dtype)(array), codegen


@intrinsic
def _call(typingctx, address, t, pointers, sizes):
    """Call the entry at ``address`` (an int64) with t, the tuple of pointers and the tuple
    of sizes spread as its arguments, in numba's calling convention: an exception raised
    in the entry propagates to the caller."""
    argtypes = SIGNATURE.args

    def codegen(context, builder, signature, args):
        addr, tv, ptrs, dims = args
        values = [tv] + [builder.extract_value(ptrs, i) for i in range(len(POINTERS))]
        values.append(dims)
        fnty = context.call_conv.get_function_type(types.void, argtypes)
        fn = builder.inttoptr(addr, fnty.as_pointer())
        status, _ = context.call_conv.call_function(builder, fn, types.void, argtypes, values)
        with cgutils.if_unlikely(builder, status.is_error):
            context.call_conv.return_status_propagate(builder, status)
        return context.get_dummy_value()

    return types.void(types.int64, types.float64, types.Tuple(_POINTER_TYPES),
                      types.UniTuple(types.int64, len(SIZES))), codegen


@kernel
def call(address, g, inp, s, out, work):
    """The law at ``address`` on the bundles (what the loop's ``law`` operation does)."""
    p = pointer
    _call(address, inp.t,
          (p(inp.q), p(inp.dq), p(inp.qd), p(inp.dqd), p(inp.ddqd), p(inp.rho), p(inp.drho),
           p(inp.H0), p(inp.b0), p(inp.C0), p(inp.G0), p(s), p(out.tau), p(out.ds),
           p(out.signals), p(work.v), p(work.m), p(g), p(inp.model.header),
           p(inp.model.params), p(inp.model.ws), p(work.y)),
          (inp.q.size, s.size, out.signals.shape[0], g.shape[0], work.v.shape[0],
           inp.model.header.size, inp.model.params.size, inp.model.ws.shape[0],
           inp.model.ws.shape[1], work.y.shape[1]))


@kernel
def bundles(t, q, dq, qd, dqd, ddqd, rho, drho, H0, b0, C0, G0, s, tau, ds, signals, v, m,
            g, header, params, ws, y, sizes):
    """(gains, LawInput, state, LawOutput, Scratch) over the pointers of ``ARGS``."""
    n, n_state, n_signals, n_gains, n_scratch = sizes[0], sizes[1], sizes[2], sizes[3], sizes[4]
    n_header, n_params, ws_rows, ws_cols, n_regressor = (sizes[5], sizes[6], sizes[7],
                                                         sizes[8], sizes[9])
    model = Plant(carray(header, n_header), carray(params, n_params),
                  carray(ws, (ws_rows, ws_cols)))
    inp = LawInput(t, carray(q, n), carray(dq, n), carray(qd, n), carray(dqd, n),
                   carray(ddqd, n), carray(rho, n), carray(drho, n), carray(H0, (n, n)),
                   carray(b0, n), carray(C0, (n, n)), carray(G0, n), model)
    out = LawOutput(carray(tau, n), carray(ds, n_state), carray(signals, (n_signals, n)))
    scratch = Scratch(carray(v, (n_scratch, n)), carray(m, (n, n)),
                      carray(y, (n, n_regressor)))
    return carray(g, (n_gains, n)), inp, carray(s, n_state), out, scratch


@routine
def no_law(t, q, dq, qd, dqd, ddqd, rho, drho, H0, b0, C0, G0, s, tau, ds, signals, v, m,
           g, header, params, ws, y, sizes):
    """An entry that commands nothing (a loop that never samples its law: the plant
    stepped between samples of a policy outside it)."""
    for i in range(sizes[0]):
        tau[i] = 0.0


def address(entry) -> int:
    """The address of the compiled ``entry`` (a numba dispatcher compiled for
    ``SIGNATURE``, or loading it from the cache now) in numba's calling convention: what
    ``call`` is passed. The dispatcher must outlive every call."""
    entry.compile(SIGNATURE)
    result = entry.overloads[SIGNATURE.args]
    return result.library.get_pointer_to_function(result.fndesc.llvm_func_name)

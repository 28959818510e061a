"""The policy's compiled sample as native object code with one C entry point.

What ``manipctl.policy`` calls for a compiled law is its engine's ``policy_step`` (the kind
loop's sampled-data path, ``engine.generate.kind_loop``), which calls the law's entry
(``engine.generate.law_entry``) through the address in ``flags[F_KIND]``. This module puts
those two compiled functions, as they are, into one LLVM module:

1. ``wrapper``: a small numba function of (t, q, dq, F, I), raw pointers, that lays the
   policy's arrays over two flat blocks (F: every float64 array, I: the int64 ones) with
   ``carray`` at the offsets of ``Layout``, writes the law entry's address into the flags
   (``law_address``: a reference to the entry's own symbol, its code linked in) and calls
   ``policy_step``. Its argument types are those the policy compiled ``policy_step`` for,
   so numba links the policy's compiled code, compiling nothing new of it;
2. ``c_entry``: the C function ``<symbol>(t, q, dq, F, I) -> int64`` around it, in plain C
   calling convention: the sample's code (-1, a joint, -2 - i), or ``LAW_RAISED`` when the
   compiled code reported an exception (numba's cfunc wrapper would call Python there);
3. ``object_code``: the linked module with everything but the C entry made internal, dead
   code removed (numba's Python wrappers of each function go, and with them every
   reference to Python and numba's runtime), emitted as position-independent object code
   for this machine's CPU. What it still calls must be the C library's (``undefined``):
   libm's functions, checked here, so that ``cc -shared ... -lm -Wl,-z,defs`` links it.

Layer: export (imports numba, llvmlite and ``kernels.law_abi``). Used by ``manipctl.export``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ManipctlError
from ..kernels import law_abi

#: what the C entry returns when the compiled code reported an exception
LAW_RAISED = -1000

#: the functions the object may leave to the C library (libm; libc's memory functions,
#: which LLVM may call for a copy or a fill); anything else is refused
C_LIBRARY = frozenset("""
    acos acosh asin asinh atan atan2 atanh cbrt ceil copysign cos cosh erf erfc exp exp2
    expm1 fabs floor fma fmax fmin fmod hypot ldexp lgamma log log10 log1p log2 nearbyint
    pow remainder rint round sin sincos sinh sqrt tan tanh tgamma trunc memcpy memmove
    memset
    """.split())
_FLOATS = frozenset(C_LIBRARY | {f + "f" for f in C_LIBRARY})


@dataclass(frozen=True)
class Layout:
    """Where each of the policy's arrays lies in the two flat blocks: ``slots[j]`` is
    (block, offset, shape), block "F" (float64) or "I" (int64)."""

    slots: tuple
    f_size: int
    i_size: int

    @classmethod
    def of(cls, arrays) -> Layout:
        slots, sizes = [], {"F": 0, "I": 0}
        for a in arrays:
            block = "I" if a.dtype == np.int64 else "F"
            if a.dtype not in (np.int64, np.float64) or not a.flags.c_contiguous:
                raise ManipctlError(f"export: an array of {a.dtype}, shape {a.shape} is not "
                                    "a C-contiguous float64 or int64 array")
            slots.append((block, sizes[block], tuple(int(d) for d in a.shape)))
            sizes[block] += a.size
        # each array gets memory of its own: two that share memory would no longer
        for j, a in enumerate(arrays):
            if any(np.shares_memory(a, b) for b in arrays[j + 1:]):
                raise ManipctlError("export: two of the policy's arrays share memory; they "
                                    "cannot be laid out apart")
        return cls(tuple(slots), sizes["F"], sizes["I"])

    def offset(self, j: int) -> int:
        return self.slots[j][1]

    def blocks(self, arrays) -> tuple[np.ndarray, np.ndarray]:
        """The arrays' current values laid out in (F, I)."""
        f, i = np.zeros(self.f_size), np.zeros(self.i_size, dtype=np.int64)
        for (block, off, _), a in zip(self.slots, arrays, strict=True):
            (i if block == "I" else f)[off:off + a.size] = a.ravel()
        return f, i


def law_address_intrinsic(entry):
    """A numba intrinsic returning the address of the compiled law entry ``entry`` (a
    dispatcher compiled for ``law_abi.SIGNATURE``) as an int64: a reference to its symbol,
    its library linked into the caller's (so the object holds the law's code)."""
    from llvmlite import ir
    from numba import types
    from numba.core import cgutils
    from numba.extending import intrinsic

    entry.compile(law_abi.SIGNATURE)
    compiled = entry.overloads[law_abi.SIGNATURE.args]
    name, library = compiled.fndesc.llvm_func_name, compiled.library

    @intrinsic
    def law_address(typingctx):
        def codegen(context, builder, signature, args):
            fnty = context.call_conv.get_function_type(types.void, law_abi.SIGNATURE.args)
            fn = cgutils.get_or_insert_function(builder.module, fnty, name)
            context.add_linking_libs([library])
            return builder.ptrtoint(fn, ir.IntType(64))

        return types.int64(), codegen

    return law_address


def _offset_intrinsic():
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def offset(typingctx, pointer, k):
        def codegen(context, builder, signature, args):
            return builder.gep(args[0], [args[1]])

        return pointer(pointer, types.int64), codegen

    return offset


def wrapper_source(layout: Layout, n: int, period: tuple[int, float],
                   kind_at: tuple[int, int]) -> str:
    """The source of ``export_step(t, q, dq, F, I)``: the policy's arrays over the blocks,
    the law's address in entry ``kind_at[1]`` of array ``kind_at[0]`` (the flags), the
    period (its place among the arguments after the arrays', its value) a constant."""
    names = [f"a{j}" for j in range(len(layout.slots))]
    arguments = [*names[:period[0]], repr(float(period[1])), *names[period[0]:]]
    lines = ["def export_step(t, q, dq, F, I):",
             f"    qa = carray(q, {n})", f"    dqa = carray(dq, {n})"]
    for name, (block, off, shape) in zip(names, layout.slots, strict=True):
        lines.append(f"    {name} = carray(offset({block}, {off}), {shape!r})")
    lines += [f"    a{kind_at[0]}[{kind_at[1]}] = law_address()",
              f"    return policy_step(t, qa, dqa, {', '.join(arguments)})"]
    return "\n".join(lines)


def wrapper(policy_step, entry, layout: Layout, n: int, period: tuple[int, float],
            kind_at: tuple[int, int]):
    """The compiled ``export_step`` and its numba signature."""
    import numba
    from numba import carray, types

    namespace = {"carray": carray, "offset": _offset_intrinsic(), "policy_step": policy_step,
                 "law_address": law_address_intrinsic(entry)}
    exec(wrapper_source(layout, n, period, kind_at), namespace)  # noqa: S102 - our source
    f, i = types.CPointer(types.float64), types.CPointer(types.int64)
    signature = types.int64(types.float64, f, f, f, i)
    # numba's reference counting on, as carray needs (its arrays own no memory: nothing
    # is counted, and the counting calls go with the dead code)
    compiled = numba.njit(signature, error_model="numpy")(namespace["export_step"])
    return compiled, signature


def c_entry(compiled, signature, symbol: str):
    """A numba code library holding ``symbol``: the C entry around ``compiled``, with
    ``compiled``'s code (and all it calls) linked in."""
    from llvmlite import ir
    from numba.core.compiler_lock import global_compiler_lock
    from numba.core.registry import cpu_target

    context = cpu_target.target_context
    target = compiled.overloads[signature.args]
    module = context.create_module(symbol)
    callee = ir.Function(module, context.call_conv.get_function_type(
        signature.return_type, signature.args), target.fndesc.llvm_func_name)
    double, i64 = ir.DoubleType(), ir.IntType(64)
    fn = ir.Function(module, ir.FunctionType(i64, [double, double.as_pointer(),
                                                   double.as_pointer(), double.as_pointer(),
                                                   i64.as_pointer()]), symbol)
    builder = ir.IRBuilder(fn.append_basic_block("entry"))
    status, out = context.call_conv.call_function(builder, callee, signature.return_type,
                                                  signature.args, fn.args)
    builder.ret(builder.select(status.is_error, ir.Constant(i64, LAW_RAISED), out))
    with global_compiler_lock:
        library = context.codegen().create_library(symbol)
        library.add_ir_module(module)
        library.add_linking_library(target.library)
        library.finalize()
    return library


def target_machine():
    """(the target machine of the object, its CPU's name): the CPU and features numba
    compiled the code for (this machine's, or $NUMBA_CPU_NAME and $NUMBA_CPU_FEATURES where
    they are set, e.g. ``generic``), position-independent code for a shared library."""
    import llvmlite.binding as llvm
    from numba.core import config

    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    cpu = config.CPU_NAME or llvm.get_host_cpu_name()
    features = (config.CPU_FEATURES if config.CPU_FEATURES is not None
                else llvm.get_host_cpu_features().flatten())
    return llvm.Target.from_default_triple().create_target_machine(
        cpu=cpu, features=features, opt=3, reloc="pic", codemodel="default"), cpu


def internalized(ir_text: str, keep: str, machine):
    """The module of ``ir_text`` with every definition but ``keep`` internal and what
    nothing reaches removed."""
    import llvmlite.binding as llvm

    module = llvm.parse_assembly(ir_text)
    for value in (*module.functions, *module.global_variables):
        if not value.is_declaration and value.name != keep:
            value.linkage = llvm.Linkage.internal
    passes = llvm.create_new_module_pass_manager()
    passes.add_global_dead_code_eliminate_pass()
    passes.add_strip_dead_prototype_pass()
    passes.run(module, llvm.create_pass_builder(
        machine, llvm.create_pipeline_tuning_options(speed_level=0)))
    module.verify()
    return module


def undefined(module) -> list[str]:
    """The functions ``module`` calls and does not define (LLVM's intrinsics aside)."""
    return sorted(f.name for f in module.functions
                  if f.is_declaration and not f.name.startswith("llvm."))


def check_undefined(names, what: str) -> None:
    """Refuse an object that needs more than the C library (numba's runtime, Python)."""
    other = [name for name in names if name not in _FLOATS]
    if other:
        shown = ", ".join(other[:6]) + (", ..." if len(other) > 6 else "")
        raise ManipctlError(f"export: {what}'s compiled code calls {shown}, outside the C "
                            "library (numba's runtime or Python): it cannot be linked into "
                            "a library of its own")


@dataclass(frozen=True)
class NativeStep:
    """The object code of the C entry ``symbol`` and what it was built from."""

    object_code: bytes
    symbol: str
    undefined: tuple           # the C library's functions it calls
    linked: tuple              # the numba functions it holds (their mangled names)
    cpu: str
    triple: str


def native_step(policy_step, entry, arrays, n: int, period: tuple[int, float],
                kind_at: tuple[int, int], symbol: str, what: str) -> NativeStep:
    """The policy's sample (``policy_step`` calling ``entry``, on ``arrays`` laid out by
    ``Layout.of(arrays)``, the period (position among them, value) a constant; the entry's
    address goes to ``arrays[kind_at[0]][kind_at[1]]``) as object code with the C entry
    ``symbol``."""
    layout = Layout.of(arrays)
    compiled, signature = wrapper(policy_step, entry, layout, n, period, kind_at)
    library = c_entry(compiled, signature, symbol)
    machine, cpu = target_machine()
    module = internalized(library.get_llvm_str(), symbol, machine)
    needs = undefined(module)
    check_undefined(needs, what)
    linked = tuple(sorted(f.name for f in module.functions
                          if not f.is_declaration and f.name != symbol))
    return NativeStep(machine.emit_object(module), symbol, tuple(needs), linked,
                      cpu, module.triple)

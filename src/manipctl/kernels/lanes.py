"""Lane views: one lane (one run) of a lock-step batch's structure-of-arrays buffers, as an
array of the per-run shape.

A batch buffer of R values per run is a C-contiguous (R, B) array, lane b of row r at
``a[r, b]`` (``kernels.batch_loop``). ``lane1``, ``lane2`` and ``lane3`` give lane b of a block
of rows as a view of shape (n,), (r, n) or (p, r, n): data ``&a[row, b]``, strides multiples
of B (the lane loop's own bound, so that LLVM can prove that lanes never touch each other's
rows), and each dimension a compile-time literal where the caller passes one (the engine's
joint count: LLVM then unrolls the joint loops of the laws called on the view). They are
numba intrinsics (LLVM IR, cacheable) and allocate nothing.

``fixed`` gives a whole (R, B) buffer the literal B as its row length, for the lane loops
that index it directly (``kernels.batch_signals``).

Imports: numba and llvmlite only. Used by ``kernels.batch_loop`` and
``kernels.batch_signals``.
"""

from llvmlite import ir
from numba import types as nbtypes
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array


def _dims(context, builder, dim_types, dim_values):
    """The view's shape: literal dimensions as constants, the others as run-time values."""
    intp = context.get_value_type(nbtypes.intp)
    return [ir.Constant(intp, ty.literal_value) if isinstance(ty, nbtypes.IntegerLiteral)
            else context.cast(builder, value, ty, nbtypes.intp)
            for ty, value in zip(dim_types, dim_values, strict=True)]


def _lane_view(arr, row, b, lanes, dims):
    """Typing and code of a lane view of the C-contiguous (R, B) array ``arr``: data
    ``&arr[row, b]``, shape ``dims`` (row-major over rows row, row + 1, ...), strides
    multiples of B (the lane loop's own bound, passed as ``lanes``)."""
    if not (isinstance(arr, nbtypes.Array) and arr.ndim == 2 and arr.layout == "C"
            and all(isinstance(d, nbtypes.Integer) for d in (row, b, lanes, *dims))):
        return None
    retty = nbtypes.Array(arr.dtype, len(dims), "A")

    def codegen(context, builder, sig, args):
        a = context.make_array(sig.args[0])(context, builder, args[0])
        row_, b_, lanes_ = (context.cast(builder, v, t, nbtypes.intp)
                            for v, t in zip(args[1:4], sig.args[1:4], strict=True))
        shape = _dims(context, builder, sig.args[4:], args[4:])
        itemsize = context.get_constant(nbtypes.intp, context.get_abi_sizeof(
            context.get_data_type(arr.dtype)))
        strides = []
        step = builder.mul(lanes_, itemsize)
        for d in reversed(shape):
            strides.insert(0, step)
            step = builder.mul(step, d)
        data = builder.gep(a.data, [builder.add(builder.mul(row_, lanes_), b_)])
        out = context.make_array(retty)(context, builder)
        populate_array(out, data=data, shape=shape, strides=strides, itemsize=itemsize,
                       meminfo=None)
        return out._getvalue()
    return retty(arr, row, b, lanes, *dims), codegen


@intrinsic(prefer_literal=True)
def lane1(typingctx, arr, row, b, lanes, n):
    """lane1(a, row, b, B, n): lane b of rows row .. row + n - 1 of the (R, B) array a, as a
    view of shape (n,)."""
    return _lane_view(arr, row, b, lanes, (n,))


@intrinsic(prefer_literal=True)
def lane2(typingctx, arr, row, b, lanes, r, n):
    """lane2(a, row, b, B, r, n): the same, r x n rows as an (r, n) view."""
    return _lane_view(arr, row, b, lanes, (r, n))


@intrinsic(prefer_literal=True)
def lane3(typingctx, arr, row, b, lanes, p, r, n):
    """lane3(a, row, b, B, p, r, n): the same as a (p, r, n) view."""
    return _lane_view(arr, row, b, lanes, (p, r, n))


@intrinsic(prefer_literal=True)
def fixed(typingctx, arr, lanes):
    """fixed(a, B): the C-contiguous (R, B) array a itself, with its second dimension the
    compile-time literal B (and its strides B * itemsize and itemsize): indexing a[r, b]
    then computes addresses from a constant row length, so that LLVM proves two rows of one
    buffer never overlap within a loop over b (with the length read at run time it must
    check it, and a loop with too many such checks stays scalar). B must be a.shape[1]."""
    if not (isinstance(arr, nbtypes.Array) and arr.ndim == 2 and arr.layout == "C"
            and isinstance(lanes, nbtypes.IntegerLiteral)):
        return None

    def codegen(context, builder, sig, args):
        a = context.make_array(sig.args[0])(context, builder, args[0])
        intp = context.get_value_type(nbtypes.intp)
        itemsize = context.get_abi_sizeof(context.get_data_type(arr.dtype))
        width = lanes.literal_value
        rows = builder.extract_value(a.shape, 0)
        out = context.make_array(arr)(context, builder)
        populate_array(out, data=a.data,
                       shape=[rows, ir.Constant(intp, width)],
                       strides=[ir.Constant(intp, width * itemsize), ir.Constant(intp, itemsize)],
                       itemsize=ir.Constant(intp, itemsize), meminfo=None)
        return out._getvalue()
    return arr(arr, lanes), codegen

"""Eight-lane vectors for Numba kernels: values that LLVM keeps as one ``<8 x float>`` (or
``<8 x double>``) register instead of eight scalars it may or may not pack.

Linear blend skinning sums sixteen numbers per influence (a bone's 4×4 matrix), dual
quaternion skinning eight; written as scalars, LLVM's vectorizers packed them 4 wide at
best. Here each eight are one :class:`Lanes` value, so a blend is one or two vector
multiply-adds per influence on any CPU (AVX does eight float32 lanes at once; narrower
targets split the vector, doubles take two registers). The functions are Numba
intrinsics, callable only from compiled code:

- :func:`load` and :func:`store` 8 consecutive numbers of a C-contiguous 1D array,
  :func:`unpack` the lanes;
- :func:`splat` x -> x in every lane; :func:`mul` and :func:`muladd` lane by lane;
- :func:`affine` the blended matrix (two halves) applied to a point -> 4 scalars;
- :func:`unit_scale` 1 / √x lane by lane (0 where x is 0).
"""

from __future__ import annotations

from typing import Any

from llvmlite import ir
from numba.core import cgutils, types
from numba.core.errors import TypingError
from numba.extending import intrinsic, models, register_model

#: Lanes per vector.
WIDTH = 8
_I32 = ir.IntType(32)
#: LLVM fast-math flags: results equal the scalar formulas up to rounding (contracting a
#: product and a sum into one fused multiply-add, reassociating), as ``fastmath=True`` does.
_FAST = ("fast",)


class Lanes(types.Type):
    """Numba type of eight numbers of one float dtype, held as one LLVM vector."""

    def __init__(self, dtype: types.Float) -> None:
        self.dtype = dtype
        super().__init__(name=f"Lanes({dtype})")


@register_model(Lanes)
class _LanesModel(models.PrimitiveModel):
    def __init__(self, dmm: Any, fe_type: Lanes) -> None:
        element = dmm.lookup(fe_type.dtype).get_value_type()
        super().__init__(dmm, fe_type, ir.VectorType(element, WIDTH))


def _lane_indices(indices: list[int]) -> ir.Constant:
    return ir.Constant(ir.VectorType(_I32, len(indices)), indices)


def _splat_value(builder: ir.IRBuilder, vector_type: ir.VectorType, first: Any,
                 second: Any = None) -> Any:
    """`first` in every lane, or in the low half with `second` in the high half."""
    v = builder.insert_element(ir.Constant(vector_type, ir.Undefined), first,
                               ir.Constant(_I32, 0))
    if second is None:
        return builder.shuffle_vector(v, v, _lane_indices([0] * WIDTH))
    v = builder.insert_element(v, second, ir.Constant(_I32, WIDTH // 2))
    half = WIDTH // 2
    return builder.shuffle_vector(v, v, _lane_indices([0] * half + [half] * half))


@intrinsic
def load(typingctx: Any, arr: types.Array, start: types.Integer) -> Any:
    """arr[start : start + 8] of a C-contiguous 1D float array (bounds not checked)."""
    if not (isinstance(arr, types.Array) and arr.ndim == 1 and arr.layout == "C"
            and isinstance(arr.dtype, types.Float)):
        raise TypingError(f"lanes.load needs a C-contiguous 1D float array, got {arr}")
    result = Lanes(arr.dtype)

    def codegen(context: Any, builder: ir.IRBuilder, sig: Any, args: Any) -> Any:
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        offset = context.cast(builder, args[1], sig.args[1], types.intp)
        ptr = builder.gep(ary.data, [offset])
        vector = context.get_value_type(result)
        return builder.load(builder.bitcast(ptr, vector.as_pointer()), align=1)

    return result(arr, start), codegen


@intrinsic
def store(typingctx: Any, arr: types.Array, start: types.Integer, a: Lanes) -> Any:
    """arr[start : start + 8] = the lanes of a, for a C-contiguous 1D array of a's dtype
    (bounds not checked)."""
    if not (isinstance(arr, types.Array) and arr.ndim == 1 and arr.layout == "C"
            and isinstance(a, Lanes) and arr.dtype == a.dtype and arr.mutable):
        raise TypingError(f"lanes.store needs a writable C-contiguous 1D array of the lanes' "
                          f"dtype, got {arr} and {a}")

    def codegen(context: Any, builder: ir.IRBuilder, sig: Any, args: Any) -> Any:
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        offset = context.cast(builder, args[1], sig.args[1], types.intp)
        ptr = builder.gep(ary.data, [offset])
        builder.store(args[2], builder.bitcast(ptr, args[2].type.as_pointer()), align=1)
        return context.get_dummy_value()

    return types.none(arr, start, a), codegen


@intrinsic
def splat(typingctx: Any, x: types.Float) -> Any:
    """x in all eight lanes."""
    if not isinstance(x, types.Float):
        raise TypingError(f"lanes.splat needs a float, got {x}")
    result = Lanes(x)

    def codegen(context: Any, builder: ir.IRBuilder, sig: Any, args: Any) -> Any:
        return _splat_value(builder, context.get_value_type(result), args[0])

    return result(x), codegen


@intrinsic
def mul(typingctx: Any, a: Lanes, b: Lanes) -> Any:
    """a · b lane by lane."""
    def codegen(context: Any, builder: ir.IRBuilder, sig: Any, args: Any) -> Any:
        return builder.fmul(args[0], args[1], flags=_FAST)

    return a(a, b), codegen


@intrinsic
def muladd(typingctx: Any, a: Lanes, b: Lanes, c: Lanes) -> Any:
    """a · b + c lane by lane (one fused multiply-add where the CPU has it)."""
    def codegen(context: Any, builder: ir.IRBuilder, sig: Any, args: Any) -> Any:
        return builder.fadd(builder.fmul(args[0], args[1], flags=_FAST), args[2],
                            flags=_FAST)

    return a(a, b, c), codegen


@intrinsic
def affine(typingctx: Any, low: Lanes, high: Lanes, x: types.Float, y: types.Float,
           z: types.Float) -> Any:
    """The 4×4 matrix held column by column in low = (c₀, c₁) and high = (c₂, c₃) (four
    lanes each) times (x, y, z, 1): c₀x + c₁y + c₂z + c₃, as four scalars."""
    dtype = low.dtype
    result = types.UniTuple(dtype, 4)

    def codegen(context: Any, builder: ir.IRBuilder, sig: Any, args: Any) -> Any:
        lo, hi, px, py, pz = (context.cast(builder, a, t, dtype) if i > 1 else a
                              for i, (a, t) in enumerate(zip(args, sig.args, strict=True)))
        one = context.get_constant(dtype, 1.0)
        both = builder.fadd(builder.fmul(lo, _splat_value(builder, lo.type, px, py),
                                         flags=_FAST),
                            builder.fmul(hi, _splat_value(builder, lo.type, pz, one),
                                         flags=_FAST), flags=_FAST)
        half = WIDTH // 2
        s = builder.fadd(builder.shuffle_vector(both, both, _lane_indices(list(range(half)))),
                         builder.shuffle_vector(both, both,
                                                _lane_indices(list(range(half, WIDTH)))),
                         flags=_FAST)
        lanes = [builder.extract_element(s, ir.Constant(_I32, i)) for i in range(half)]
        return context.make_tuple(builder, result, lanes)

    return result(low, high, x, y, z), codegen


@intrinsic
def unpack(typingctx: Any, a: Lanes) -> Any:
    """The eight lanes as a tuple of scalars."""
    result = types.UniTuple(a.dtype, WIDTH)

    def codegen(context: Any, builder: ir.IRBuilder, sig: Any, args: Any) -> Any:
        values = [builder.extract_element(args[0], ir.Constant(_I32, i)) for i in range(WIDTH)]
        return context.make_tuple(builder, result, values)

    return result(a), codegen


@intrinsic
def unit_scale(typingctx: Any, a: Lanes) -> Any:
    """√x / x in each lane x, that is 1 / √x (the factor that scales a vector whose squared
    length is x to unit length), and 0 where x is 0 or negative."""
    def codegen(context: Any, builder: ir.IRBuilder, sig: Any, args: Any) -> Any:
        x = args[0]
        element = "f32" if x.type.element == ir.FloatType() else "f64"
        sqrt = cgutils.get_or_insert_function(builder.module, ir.FunctionType(x.type, [x.type]),
                                              f"llvm.sqrt.v{WIDTH}{element}")
        scale = builder.fdiv(builder.call(sqrt, [x]), x, flags=_FAST)
        positive = builder.fcmp_ordered(">", x, ir.Constant(x.type, None))
        return builder.select(positive, scale, ir.Constant(x.type, None))

    return a(a), codegen

"""Borrowed arrays: the compiled loops' arguments without numba's reference counts.

numba counts references to every array it got from Python (a "meminfo" that holds the numpy
array): each view (``work[0]``, ``ref_table[row]``), each unpacking of a tuple of arrays and each
call of a function that is not inlined increments and decrements that count, atomically. One
control period of :func:`usv_mj.fastloop_plant.plant_block` did ~150 such pairs, ~300 locked
instructions, which measured ~2 us per period: about the whole cost of the laws at 1 kHz (count:
gdb on ``NRT_incref``; cost: ``python bench/bench_plant.py``, which prints the block with and
without this).

:func:`borrowed` returns its argument (an array, or a tuple of arrays, scalars and tuples, nested)
with every array's meminfo and parent set to null: the same data, shape and strides, so every
read and write is the one the loop made before, bit for bit, while numba's increments and
decrements see a null meminfo and do nothing. The arrays are borrowed from the Python caller,
which holds them for the whole call; the loops never return, store or allocate an array, so no
count is needed (``tests/test_fastloop_borrow.py``).
"""
from __future__ import annotations

import numba
from llvmlite import ir
from numba import types
from numba.extending import intrinsic


def _strip(context, builder, typ, value):
    if isinstance(typ, types.Array):
        model = context.data_model_manager[typ]
        for field in ("meminfo", "parent"):
            index = model.get_field_position(field)
            value = builder.insert_value(value, ir.Constant(value.type.elements[index], None), index)
        return value
    if isinstance(typ, types.BaseTuple):
        for index, member in enumerate(typ.types):
            item = builder.extract_value(value, index)
            value = builder.insert_value(value, _strip(context, builder, member, item), index)
        return value
    return value


@intrinsic
def borrowed(typingctx, value):
    """``value`` (an array, or a tuple of arrays, scalars and tuples) with null meminfos."""
    sig = value(value)

    def codegen(context, builder, signature, args):
        return _strip(context, builder, signature.args[0], args[0])
    return sig, codegen


@numba.njit(cache=True)
def meminfo_is_null(array) -> bool:
    """Whether ``array`` (inside compiled code) carries no reference count (for the tests)."""
    return _meminfo_address(array) == 0


@intrinsic
def _meminfo_address(typingctx, array):
    sig = types.intp(array)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, value=args[0])
        return builder.ptrtoint(ary.meminfo, ir.IntType(64))
    return sig, codegen


@numba.njit(cache=True)
def borrowed_null(array) -> bool:
    """``meminfo_is_null(borrowed(array))`` compiled (for the tests)."""
    return _meminfo_address(borrowed(array)) == 0

"""How kernels hand each other their arguments: named tuples of arrays without
reference counting, `borrowed` by value (numba flattens one into an argument per
array's pointer, shape and strides) or `by_reference` by its address (one argument);
and constants as `run_time` values, which do not compile a kernel again."""

from numba.core import cgutils, types
from numba.core.datamodel import models
from numba.core.imputils import impl_ret_borrowed
from numba.core.typing.templates import AttributeTemplate
from numba.extending import infer_getattr, intrinsic, lower_getattr_generic, register_model


def unowned_array(context, builder, kind, value):
    """Array ``value`` of numba type ``kind`` with its memory-info pointer null: a view of
    an array someone else keeps alive, bound and passed on with no reference counting
    (an atomic increment and decrement per array and call: with a tuple of twenty arrays
    that made the transport ten times slower)."""
    array = context.make_array(kind)(context, builder, value)
    array.meminfo = cgutils.get_null_value(array.meminfo.type)
    array.parent = cgutils.get_null_value(array.parent.type)
    return array._getvalue()


def unowned(context, builder, kind, value):
    """Tuple ``value`` of numba type ``kind`` with its arrays `unowned_array`."""
    for k, member in enumerate(kind):
        if isinstance(member, types.Array):
            array = unowned_array(context, builder, member, builder.extract_value(value, k))
            value = builder.insert_value(value, array, k)
    return value


@intrinsic
def borrowed(typingctx, values):
    """The tuple ``values`` with its arrays not reference counted (`unowned`): views of
    arrays the caller keeps alive."""

    def codegen(context, builder, signature, args):
        return unowned(context, builder, signature.args[0], args[0])

    return values(values), codegen


class Reference(types.Type):
    """The numba type of `by_reference`'s value: the address of a named tuple, read
    field by field like the tuple."""

    def __init__(self, target):
        self.target = target
        super().__init__(name=f"Reference({target})")


@register_model(Reference)
class ReferenceModel(models.PrimitiveModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, dmm.lookup(fe_type.target).get_data_type().as_pointer())


@infer_getattr
class ReferenceFields(AttributeTemplate):
    key = Reference

    def generic_resolve(self, reference, attr):
        if attr in reference.target.fields:
            return reference.target.types[reference.target.fields.index(attr)]


@lower_getattr_generic(Reference)
def reference_field(context, builder, kind, address, attr):
    k = kind.target.fields.index(attr)
    member = kind.target.types[k]
    value = context.data_model_manager[member].load_from_data_pointer(
        builder, cgutils.gep_inbounds(builder, address, 0, k)
    )
    if isinstance(member, types.Array):  # null already: a constant, its counting folds away
        value = unowned_array(context, builder, member, value)
    return impl_ret_borrowed(context, builder, member, value)


@intrinsic
def by_reference(typingctx, values):
    """The named tuple ``values`` (of arrays the caller keeps alive, not reference
    counted: `unowned`) as its address in the caller's frame, which a kernel passes on
    as one argument where the tuple is one per array's pointer, shape and strides (the
    transport's tuples are ~300): its fields read as the tuple's."""

    def codegen(context, builder, signature, args):
        kind = signature.args[0]
        model = context.data_model_manager[kind]
        address = cgutils.alloca_once(builder, model.get_data_type())
        builder.store(model.as_data(builder, unowned(context, builder, kind, args[0])), address)
        return address

    return Reference(values)(values), codegen


@intrinsic
def run_time(typingctx, value):
    """``value``, typed as a run-time value of its type, not as the constant it is: a
    kernel called with a constant is compiled again for that value, and numba's type
    inference calls kernels with a counter's or a flag's first value (``n = 0``) before
    it widens to the type of all of them."""

    def codegen(context, builder, signature, args):
        return context.cast(builder, args[0], signature.args[0], signature.return_type)

    return types.unliteral(value)(value), codegen

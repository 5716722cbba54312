"""A faster ``__init__`` for the frozen dataclasses a frame pair makes a dozen of.

Stage: pointing, speed (issue 15). ``@dataclass(frozen=True)`` generates an ``__init__``
that sets each field through ``object.__setattr__`` (a frozen class's own ``__setattr__``
refuses): about 0.1 us a field, 1.5 us for a :class:`pwb.pointing.ray.PointingRay`.
:func:`fast_init` replaces it by one with the same signature and defaults that writes the
fields into the new instance's ``__dict__`` directly; the instance is the same (same
``__dict__``, still frozen, same ``repr``, ``==`` and hash). Imports nothing of
:mod:`pwb`.
"""

from __future__ import annotations

import dataclasses


def fast_init(cls: type) -> type:
    """Give dataclass ``cls`` an ``__init__`` that fills ``__dict__`` in one go.

    Only for dataclasses without ``__post_init__``, init-only variables, ``default_factory``,
    keyword-only fields or slots (what the generated ``__init__`` does beyond setting each
    field); raises ``TypeError`` for any other.

    Returns
    -------
    cls
        The same class (used as a decorator above ``@dataclass``).
    """
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls.__name__} is not a dataclass; put @fast_init above @dataclass")
    fields = dataclasses.fields(cls)
    if (hasattr(cls, "__post_init__") or hasattr(cls, "__slots__")
            or any(not f.init or f.default_factory is not dataclasses.MISSING or f.kw_only
                   for f in fields)):
        raise TypeError(f"{cls.__name__}: fast_init covers plain fields only (no "
                        "__post_init__, slots, default_factory, init=False or kw_only)")
    names = [f.name for f in fields]
    params = [f.name if f.default is dataclasses.MISSING else f"{f.name}=__d_{f.name}"
              for f in fields]
    # the instance and its dict under names no field can shadow (dataclasses' own trick)
    body = "".join(f"    __fast_init_dict__[{n!r}] = {n}\n" for n in names)
    src = (f"def __init__(__fast_init_self__, {', '.join(params)}):\n"
           f"    __fast_init_dict__ = __fast_init_self__.__dict__\n{body}")
    ns = {f"__d_{f.name}": f.default for f in fields if f.default is not dataclasses.MISSING}
    exec(src, ns)  # noqa: S102 (generated from the field names, as dataclasses does)
    init = ns["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__doc__ = cls.__init__.__doc__
    cls.__init__ = init
    return cls

"""A cached compiled loop called with compiled kernels among its arguments.

numba types a compiled function passed as an argument by its identity, which differs in each
process, so its cache would never be hit.  Typed as a first-class function of the kernel's
signature (``sources.KERNEL``) instead, one compilation serves every kernel of that signature
and is cached like any other; the kernel is then called through its address (pass it as its
``sources.Address``: a kernel itself has its address looked up at every call).
"""

from __future__ import annotations

import warnings

from numba.core.dispatcher import Dispatcher
from numba.core.errors import NumbaExperimentalFeatureWarning

from beltlab.integrators.sources import KERNEL, Address


def _type(dispatcher: Dispatcher, value):
    if isinstance(value, (Dispatcher, Address)):
        return KERNEL
    if isinstance(value, tuple):
        from numba.core import types

        return types.BaseTuple.from_types([_type(dispatcher, v) for v in value])
    return dispatcher.typeof_pyval(value)


def entry(dispatcher: Dispatcher, args: tuple):
    """The compiled entry of ``dispatcher`` for ``args``, its kernels typed by their signature;
    compiled, or loaded from numba's cache, on the first call of these types."""
    sig = tuple(_type(dispatcher, a) for a in args)
    found = dispatcher.overloads.get(sig)
    if found is None:
        with warnings.catch_warnings():  # (the feature is marked experimental; it is what is used)
            warnings.simplefilter("ignore", NumbaExperimentalFeatureWarning)
            dispatcher.compile(sig)
        found = dispatcher.overloads[sig]
    return found.entry_point

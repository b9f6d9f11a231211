"""Chipmunk's bodies and step, reached from numba-compiled code.

A traverse env step is 25 physics steps, and chipmunk's own step for the car's three bodies
takes about 0.55 µs; reading and writing the bodies through pymunk's cffi layer and calling back
into Python around every step took 7 µs more. So the whole substep loop runs compiled: it reads
each body's position, velocity, angle and rate and writes its force and torque straight in
chipmunk's ``cpBody`` struct, and calls ``cpSpaceStep`` through its address.

The struct is opaque in pymunk's cffi declarations, so :func:`body_layout` finds the fields'
places by writing known values through chipmunk's own setters and reading the memory back,
checks every place both ways, and answers ``None`` where anything disagrees; callers then keep
the portable cffi path, which computes the same numbers bit for bit (the compiled loop does the
same arithmetic in the same order). The addresses are live for as long as pymunk holds the
bodies and the space; they are re-read after unpickling, never stored in a pickle.

This module never imports gymnasium.
"""

from __future__ import annotations

import functools

import numpy as np
import pymunk
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

# pymunk's own cffi layer (its Body and Space properties call the same functions).
from pymunk._chipmunk import ffi as _ffi
from pymunk._chipmunk import lib as _lib

FIELDS = ("px", "py", "vx", "vy", "fx", "fy", "angle", "spin", "torque")
"""The ``cpBody`` fields the compiled loop uses, in the order of :func:`body_layout`'s offsets."""
LAYOUT_PX, LAYOUT_PY, LAYOUT_VX, LAYOUT_VY, LAYOUT_FX, LAYOUT_FY, LAYOUT_ANGLE, LAYOUT_SPIN, LAYOUT_TORQUE = range(9)
PROBE_WORDS = 24
"""8-byte words searched from the start of a ``cpBody``: Chipmunk 7 keeps these fields within
its first 17, and the struct is over 30 words long."""


@intrinsic
def load_word(typingctx, address, index):
    """The float64 at ``address + 8 * index`` (a raw chipmunk pointer, as an integer)."""
    sig = types.float64(types.uintp, types.intp)

    def codegen(context, builder, signature, args):
        pointer = builder.inttoptr(args[0], ir.DoubleType().as_pointer())
        return builder.load(builder.gep(pointer, [args[1]]))

    return sig, codegen


@intrinsic
def store_word(typingctx, address, index, value):
    """Write the float64 ``value`` at ``address + 8 * index``."""
    sig = types.void(types.uintp, types.intp, types.float64)

    def codegen(context, builder, signature, args):
        pointer = builder.inttoptr(args[0], ir.DoubleType().as_pointer())
        builder.store(args[2], builder.gep(pointer, [args[1]]))
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def space_step(typingctx, function, space, dt):
    """Call ``cpSpaceStep(space, dt)`` through the function's address (kept out of the compiled
    code as a constant, so numba's cache stays valid across processes)."""
    sig = types.void(types.uintp, types.uintp, types.float64)

    def codegen(context, builder, signature, args):
        opaque = ir.IntType(8).as_pointer()
        kind = ir.FunctionType(ir.VoidType(), [opaque, ir.DoubleType()])
        callee = builder.inttoptr(args[0], kind.as_pointer())
        builder.call(callee, [builder.inttoptr(args[1], opaque), args[2]])
        return context.get_dummy_value()

    return sig, codegen


def address(pointer: object) -> int:
    """A cffi pointer (a body's, the space's) as an integer."""
    return int(_ffi.cast("uintptr_t", pointer))


def step_function_address() -> int:
    """``cpSpaceStep``'s address in pymunk's chipmunk library."""
    return address(_ffi.addressof(_lib, "cpSpaceStep"))


def _words(handle: object) -> np.ndarray:
    return np.frombuffer(_ffi.buffer(_ffi.cast("char *", handle), 8 * PROBE_WORDS), dtype=np.float64).copy()


def _find(words: np.ndarray, values: tuple[float, ...]) -> int | None:
    """The only index where ``values`` stand one after another, or None."""
    n = len(values)
    hits = [i for i in range(PROBE_WORDS - n + 1) if all(words[i + k] == values[k] for k in range(n))]
    return hits[0] if len(hits) == 1 else None


@functools.cache
def body_layout() -> tuple[int, ...] | None:
    """Word offsets of ``FIELDS`` in chipmunk's ``cpBody``, or None if they cannot be trusted.

    Found on a scratch body with values no other field holds (positions and angles are also
    cached in the body's transform, so the angle is chosen so its cosine and sine differ from
    every probe value, and the position is read where chipmunk integrates it, ``p``: the first
    of the two places it appears). Then checked: values written to the force and torque places
    must read back through chipmunk's getters, and a free step must move the read position,
    angle and velocity exactly as the getters see them.
    """
    body = pymunk.Body(2.0, 3.0)
    h = body._body
    probe = {"p": (101.25, 202.5), "v": (303.75, 404.125), "f": (505.5, 606.625), "a": 0.3125}
    probe.update({"w": 808.875, "t": 909.0625})
    _lib.cpBodySetAngle(h, probe["a"])
    _lib.cpBodySetPosition(h, probe["p"])
    _lib.cpBodySetVelocity(h, probe["v"])
    _lib.cpBodySetForce(h, probe["f"])
    _lib.cpBodySetAngularVelocity(h, probe["w"])
    _lib.cpBodySetTorque(h, probe["t"])
    words = _words(h)
    # p appears twice (p and the transform's translation): take the first, p itself.
    p_hits = [i for i in range(PROBE_WORDS - 1) if words[i] == probe["p"][0] and words[i + 1] == probe["p"][1]]
    places = [p_hits[0] if p_hits else None, _find(words, probe["v"]), _find(words, probe["f"])]
    places += [_find(words, (probe["a"],)), _find(words, (probe["w"],)), _find(words, (probe["t"],))]
    if any(place is None for place in places):
        return None
    p, v, f, a, w, t = places
    layout = (p, p + 1, v, v + 1, f, f + 1, a, w, t)
    if len(set(layout)) != len(layout):
        return None
    # Writes through the found places must be what chipmunk reads.
    memory = np.frombuffer(_ffi.buffer(_ffi.cast("char *", h), 8 * PROBE_WORDS), dtype=np.float64)
    memory[f], memory[f + 1], memory[t] = -1.5, 2.75, -3.125
    force = _lib.cpBodyGetForce(h)
    if (force.x, force.y, _lib.cpBodyGetTorque(h)) != (-1.5, 2.75, -3.125):
        return None
    # And a step must move what is read there exactly as chipmunk's getters report it.
    space = pymunk.Space()
    space.add(body)
    space.step(0.001)
    words = _words(h)
    position, velocity = _lib.cpBodyGetPosition(h), _lib.cpBodyGetVelocity(h)
    seen = (position.x, position.y, velocity.x, velocity.y, _lib.cpBodyGetAngle(h), _lib.cpBodyGetAngularVelocity(h))
    read = tuple(float(words[k]) for k in (p, p + 1, v, v + 1, a, w))
    if seen != read or read[0] == probe["p"][0]:
        return None
    space.remove(body)
    return layout

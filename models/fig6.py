"""The paper's Fig. 6: a wave runs through a table (build123d).

Rossignac & Kaul 1994, Fig. 6: "The legs and top of the table are BIPs
controlled by a block, a cone, another cone with the opposite orientation, and
the initial block again. The metamorphosis transforms each block into itself,
but, because of the intermediate control-cones, produces the effect of a wave.
The waves are offset in phase between the three components."

Each part is a cubic BIP block -> cone -> inverted cone -> block. All four
controls of a part span the same heights, and support functions add, so every
intermediate shape spans them too: the legs always reach into the top and the
table stays one solid. The cones' radii equal the block's half-size along the
table, so the top keeps its length and the legs their footprint's extent; what
moves is the bulk, up and then down each part. The parts run one after another
(left leg, top, right leg), each over half of the animation: a wave from left to
right. A frame is the union of the three parts.

    bipcad morph models/fig6.py -t 0:1:9 -o frames      # components(): an assembly
"""
from __future__ import annotations

__all__ = ["fig6_components", "components", "LINEAR_DEFLECTION", "ANGULAR_DEFLECTION",
           "TOLERANCE", "ANGULAR_TOLERANCE"]

LINEAR_DEFLECTION = 0.01  # model units (OCCT's linear deflection)
ANGULAR_DEFLECTION = 0.3  # radians
TOLERANCE, ANGULAR_TOLERANCE = LINEAR_DEFLECTION, ANGULAR_DEFLECTION  # their old names


def _block_cone_cone_block(size, radius: float, z0: float, height: float, at=(0.0, 0.0)):
    """The four controls of one part: block, cone (apex up), cone (apex down), block,
    all spanning z0 .. z0 + height and centred over ``at``."""
    from build123d import Align, Box, Cone, Pos

    base = (Align.CENTER, Align.CENTER, Align.MIN)
    place = Pos(at[0], at[1], z0)
    block = place * Box(size[0], size[1], height, align=base)
    up = place * Cone(radius, 0.0, height, align=base)
    down = place * Cone(0.0, radius, height, align=base)
    last = place * Box(size[0], size[1], height, align=base)
    for part, label in zip((block, up, down, last), ("block", "cone", "inverted cone", "block")):
        part.label = label
    return [block, up, down, last]


def _leg_offsets(length: float, width: float, leg_size: float, legs: int, leg_inset: float) -> tuple[float, float]:
    """(x, y): the legs' centres are at (+-x, +-y), checked to stand under the top apart."""
    x = length / 2 - leg_inset
    if x - leg_size / 2 <= -x + leg_size / 2 or x + leg_size / 2 > length / 2:
        raise ValueError(f"fig6_components: leg_inset {leg_inset:g} puts the legs outside the top or into "
                         f"each other (it must be at least {leg_size / 2:g} and less than "
                         f"{length / 2 - leg_size / 2:g})")
    y = width / 2 - leg_inset / 2 if legs == 4 else 0.0
    if legs == 4 and y - leg_size / 2 <= -y + leg_size / 2:
        raise ValueError(f"fig6_components: four legs of size {leg_size:g} at inset {leg_inset:g} run into each "
                         f"other across a top {width:g} wide")
    return x, y


def fig6_components(length: float = 4.0, width: float = 2.0, height: float = 2.0, top_thickness: float = 0.3,
                    leg_size: float = 0.4, legs: int = 2, leg_inset: float = 1.2, wave: float = 0.25):
    """The table of Fig. 6 as an assembly of morphing parts.

    Parameters
    ----------
    length, width : float
        The top's size along x and y.
    height : float
        Height of the underside of the top (the legs' length).
    top_thickness : float
    leg_size : float
        Side of the legs' square section.
    legs : int
        2 (the paper's three components: top and two legs, along x) or 4
        (one at each corner).
    leg_inset : float
        Distance of the legs' centres in from the top's ends (x), and for four
        legs half of that in from its sides (y). The top's underside shrinks to
        about 55 % of its length while it morphs, so legs well inside it stay
        under it.
    wave : float
        Delay between the left legs, the top and the right legs, as a fraction
        of the animation (0 <= wave < 0.5; 0 morphs everything together). Each
        part morphs over ``1 - 2 * wave`` of it.

    Returns
    -------
    list of bipcad.Component : left leg(s), top, right leg(s)
    """
    from bipcad.exact.assembly import Component

    if legs not in (2, 4):
        raise ValueError(f"fig6_components: legs must be 2 or 4, got {legs!r}")
    if not 0.0 <= wave < 0.5:
        raise ValueError(f"fig6_components: wave must be in [0, 0.5), got {wave!r}")
    if min(length, width, height, top_thickness, leg_size) <= 0:
        raise ValueError("fig6_components: sizes must be positive")
    x, y = _leg_offsets(length, width, leg_size, legs, leg_inset)
    duration = 1.0 - 2.0 * wave
    # the legs reach half-way into the top, so the parts overlap whatever their shapes
    leg_height = height + top_thickness / 2

    def leg(sx, sy, name, phase):
        ctrl = _block_cone_cone_block((leg_size, leg_size), leg_size / 2, 0.0, leg_height, (sx * x, sy * y))
        return Component(ctrl, phase, phase + duration, name)

    sides = [(-1, 0)] if legs == 2 else [(-1, -1), (-1, 1)]
    left = [leg(sx, sy, f"leg {'left' if legs == 2 else ('front' if sy < 0 else 'back') + ' left'}", 0.0)
            for sx, sy in sides]
    right = [leg(-sx, sy, c.name.replace("left", "right"), 2 * wave) for (sx, sy), c in zip(sides, left)]
    top = Component(_block_cone_cone_block((length, width), length / 2, height, top_thickness), wave,
                    wave + duration, "top")
    return [*left, top, *right]


def components():
    """The model-file entry point: an assembly (``bipcad morph models/fig6.py``)."""
    return fig6_components()

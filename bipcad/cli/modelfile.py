"""Model files: Python files that build a morph's controls, or an assembly's parts.

``models/fig4.py`` defines ``controls()`` (the control solids, in order);
``models/fig6.py`` defines ``components()`` (:class:`~bipcad.Component`
parts); ``file.py:expression`` evaluates an expression in the file's namespace
(``models/fig3.py:fig3_controls(tilt=60)``). Optional ``LINEAR_DEFLECTION``
(model units) and ``ANGULAR_DEFLECTION`` (radians) in the file set how finely
curved faces are tessellated (their old names ``TOLERANCE`` /
``ANGULAR_TOLERANCE`` work too); by default the deflection is relative to each
control's size (:data:`bipcad.cad.brep.RELATIVE_DEFLECTION`).
A model that fails, or gives something that is not solids or parts, raises a
:class:`~bipcad.core.errors.BipcadError` naming the file (and the control).
"""
from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass

from bipcad.core.errors import BipcadError
from bipcad.io.limits import regular_file

__all__ = ["is_model", "Model", "read_model", "load_model", "load_assembly", "model_errors", "MAX_TRIANGLES",
           "estimated_triangles"]


def is_model(spec: str) -> bool:
    """A model file (``models/fig4.py``) or a call into one (``models/fig3.py:fig3_controls(tilt=60)``).

    Parameters
    ----------
    spec : str
        A path as given on the command line.

    Returns
    -------
    bool : by the name alone (the file is not read)
    """
    return spec.endswith(".py") or ".py:" in spec


@dataclass
class Model:
    """What a model file gave: ``kind`` "controls" (one BIP) or "assembly" (Component parts)."""

    spec: str
    path: str
    kind: str
    items: list
    linear_deflection: float | None  # None: relative to each control's size (bipcad.cad.brep.RELATIVE_DEFLECTION)
    angular_deflection: float | None  # None: bipcad.cad.brep.ANGULAR_DEFLECTION
    offsets: object = None  # (K, 3) float from the file's OFFSETS, or None
    turns: object = None  # per control a bipcad.io.offsets.Turn from the OFFSETS file's "turns", or None

    @property
    def tessellation(self) -> str:
        """The file's tessellation in words: ``linear deflection 0.01, angular 0.3 rad``."""
        from bipcad.cad.brep import ANGULAR_DEFLECTION, RELATIVE_DEFLECTION

        lin = (f"{self.linear_deflection:g}" if self.linear_deflection is not None
               else f"{RELATIVE_DEFLECTION:g} of each control's bounding-box diagonal")
        ang = self.angular_deflection if self.angular_deflection is not None else ANGULAR_DEFLECTION
        return f"linear deflection {lin}, angular {ang:g} rad"

    @property
    def tolerance(self) -> float:
        """The old name of ``linear_deflection`` (NaN when it is relative: see ``tessellation``)."""
        return float("nan") if self.linear_deflection is None else self.linear_deflection

    @property
    def angular_tolerance(self) -> float:
        """The old name of ``angular_deflection``, its default filled in."""
        from bipcad.cad.brep import ANGULAR_DEFLECTION

        return ANGULAR_DEFLECTION if self.angular_deflection is None else self.angular_deflection


def read_model(spec: str, params: dict | None = None) -> Model:
    """Run a model file and take its controls or parts.

    ``spec`` is ``file.py`` -- its ``components()`` (an assembly) or else its
    ``controls()`` -- or ``file.py:expression``, an expression evaluated in the
    file's namespace (``models/fig3.py:fig3_controls(tilt=60)``,
    ``models/fig6.py:fig6_components(legs=4)``): a list of control solids, or of
    :class:`~bipcad.Component` parts. Optional ``LINEAR_DEFLECTION`` and
    ``ANGULAR_DEFLECTION`` (or their old names ``TOLERANCE`` / ``ANGULAR_TOLERANCE``)
    in the file set the tessellation.

    Parameters
    ----------
    spec : str
        ``file.py`` or ``file.py:expression``.
    params : dict, optional
        Keyword arguments for ``controls()`` (``bipcad edit``'s inputs).

    Returns
    -------
    Model
        ``kind`` "controls" (``items``: the n control solids) or "assembly"
        (``items``: the Component parts); ``offsets`` (n, 3) float or None.

    Raises
    ------
    BipcadError
        No such file, the model fails, or it gives no list of solids or parts.
    """
    import runpy

    from bipcad.exact.assembly import Component

    path, _, call = spec.partition(".py:")
    path = path + ".py" if call else spec
    if not os.path.exists(path):
        raise BipcadError(f"{path}: no such file")
    regular_file(path, "a model file (.py)")  # runpy would wait for ever on a FIFO
    with model_errors(path):
        space = runpy.run_path(path)
    made, what = _run_model(path, call, space, params)
    items = _model_items(path, what, made)
    parts = [isinstance(i, Component) for i in items]
    lin, ang = _deflections(path, space)
    model = Model(spec, path, "assembly" if items and all(parts) else "controls", items, lin, ang)
    model.offsets = _offsets(path, space)
    given = space.get("OFFSETS")
    if isinstance(given, (str, os.PathLike)):  # the saved file's rotations and scales, if any
        from bipcad.io.offsets import read_turns

        model.turns = read_turns(os.path.join(os.path.dirname(os.path.abspath(path)), os.fspath(given)))
    return model


def _run_model(path: str, call: str, space: dict, params: dict | None) -> tuple[object, str]:
    """What the model gave: its expression's value, else ``components()``'s, else
    ``controls(**params)``'s; and which of them, for the messages."""
    if call:
        with model_errors(path, call):
            return eval(call, space), call  # the user's own expression over the user's own file
    if callable(space.get("components")):
        with model_errors(path, "components()"):
            return space["components"](), "components()"
    if callable(space.get("controls")):
        with model_errors(path, "controls()"):
            return space["controls"](**(params or {})), "controls()"
    raise BipcadError(f"{path}: a model file must define controls() returning the control solids, or "
                      f"components() returning bipcad.Component parts")


def _model_items(path: str, what: str, made) -> list:
    """The model's list of solids, or of Component parts (never a mix of both)."""
    from bipcad.exact.assembly import Component

    if isinstance(made, (str, bytes)) or not hasattr(made, "__iter__") or _is_shape(made):
        hint = "; put it in a list with the other controls" if _is_shape(made) else ""
        raise BipcadError(f"{path}: {what} gave {_a(type(made).__name__)}, not a list of solids or parts{hint}")
    items = list(made)
    parts = [isinstance(i, Component) for i in items]
    if any(parts) and not all(parts):
        raise BipcadError(f"{path}: {what} mixes Component parts and plain solids; give one or the other")
    if what == "components()" and (not items or not all(parts)):
        kinds = sorted({type(i).__name__ for i in items if not isinstance(i, Component)})
        raise BipcadError(f"{path}: components() must return bipcad.Component parts"
                          + (f", got {', '.join(kinds)}" if kinds else ", got none"))
    return items


def _offsets(path: str, space: dict):
    """A model file's ``OFFSETS``: the viewer's saved offsets file (a path relative to the
    model file) or a list of ``[x, y, z]``, one per control; None where it sets none."""
    from bipcad.core.errors import InvalidParameter
    from bipcad.io.offsets import parse_offsets, read_offsets

    given = space.get("OFFSETS")
    if given is None:
        return None
    try:
        if isinstance(given, (str, os.PathLike)):
            return read_offsets(os.path.join(os.path.dirname(os.path.abspath(path)), os.fspath(given)))
        return parse_offsets(list(given), None, f"{path}: OFFSETS")
    except InvalidParameter as exc:  # a list's messages already start with "path: OFFSETS"
        msg = str(exc)
        raise BipcadError(msg if msg.startswith(f"{path}: ") else f"{path}: OFFSETS: {msg}") from None
    except TypeError:
        raise BipcadError(f"{path}: OFFSETS must be an offsets file's name or a list of [x, y, z]") from None


def _deflections(path: str, space: dict):
    """A model file's ``LINEAR_DEFLECTION`` / ``ANGULAR_DEFLECTION`` (or their old names;
    both names with different values is a mistake), checked; None where it sets none."""
    from bipcad.cad.brep import deflection_parameters
    from bipcad.core.errors import InvalidParameter

    given = {}
    for new, old in (("LINEAR_DEFLECTION", "TOLERANCE"), ("ANGULAR_DEFLECTION", "ANGULAR_TOLERANCE")):
        if new in space and old in space and space[new] != space[old]:
            raise BipcadError(f"{path}: {new} = {space[new]!r} and {old} = {space[old]!r} name the same "
                              f"tessellation parameter ({old} is its old name); set only {new}")
        name = new if new in space or old not in space else old  # the name the file uses
        given[name] = (new, space.get(new, space.get(old)))
    out = []
    for name, (new, value) in given.items():
        try:
            out.append(deflection_parameters(value)[0])  # the same check for both: positive and finite
        except InvalidParameter as exc:
            unit = "radians" if "ANGULAR" in name else "model units"
            alias = f" ({name} is the old name of {new})" if name != new else ""
            raise BipcadError(f"{path}: {str(exc).replace('linear_deflection', name)}{alias}; set {name} to a "
                              f"positive number of {unit} (e.g. {name} = {0.3 if 'ANGULAR' in name else 0.01}), "
                              f"or remove it for the default") from None
    return tuple(out)


def load_assembly(spec, basis=None):
    """The :class:`~bipcad.exact.assembly.Assembly` of a model whose parts are
    :class:`~bipcad.Component` s (``models/fig6.py``), built at the
    file's ``LINEAR_DEFLECTION`` / ``ANGULAR_DEFLECTION``.

    Parameters
    ----------
    spec : str or Model
        As for :func:`read_model`, or a :class:`Model` already read.
    basis : basis, optional
        Every part's basis (default: each Component's own).

    Returns
    -------
    bipcad.exact.assembly.Assembly
    """
    from bipcad.exact.assembly import Assembly

    model = spec if isinstance(spec, Model) else read_model(spec)
    if model.kind != "assembly":
        raise BipcadError(f"{model.spec}: not an assembly (it gives control solids, not Component parts)")
    from bipcad.polyhedron.base import Polyhedron

    for part in model.items:
        for i, c in enumerate(part.controls):
            if isinstance(c, Polyhedron):
                try:
                    _checked(c)
                except BipcadError as exc:
                    raise BipcadError(f"{model.path} part {part.name or '?'} control {i}: {exc}") from None
    return Assembly.build(model.items, basis, model.linear_deflection, model.angular_deflection)


def load_model(spec) -> list:
    """The control polyhedra of a model (``models/fig4.py``: its ``controls()``;
    see :func:`read_model`), CAD solids tessellated at the file's deflections.

    Parameters
    ----------
    spec : str or Model
        As for :func:`read_model`, or a :class:`Model` already read (not an assembly).

    Returns
    -------
    list of (n,) Polyhedron (or lists of convex pieces), moved by the file's OFFSETS
    """
    model = spec if isinstance(spec, Model) else read_model(spec)
    if model.kind == "assembly":
        raise BipcadError(f"{model.spec}: this model is an assembly of parts (Components): bipcad morph and "
                          f"bipcad info take it, on its own (bipcad morph {model.spec} -t 0:1:9 -o frames); "
                          f"to verify, give one part's controls")
    if len(model.items) < 1:
        raise BipcadError(f"{model.spec}: the model gave no controls")
    out = []
    for i, c in enumerate(model.items):
        label = getattr(c, "label", "") or f"control {i}"  # build123d's own name for a part
        try:
            out.append(_one_control(c, model, label))
        except BipcadError as exc:
            raise BipcadError(f"{model.path} control {i}: {exc}") from None
        except (ImportError, MemoryError):
            raise
        except Exception as exc:  # the CAD kernel refused (OCCT's Standard_Failure and kin)
            named = "" if label == f"control {i}" else f" ({label})"
            raise BipcadError(f"{model.path} control {i}{named}: the tessellation failed at "
                              f"{model.tessellation} ({type(exc).__name__}: {exc}); check LINEAR_DEFLECTION and "
                              f"ANGULAR_DEFLECTION in the model file, or remove them for the defaults") from None
    if model.offsets is not None:
        from bipcad.io.offsets import apply_offsets, apply_turns

        if len(model.offsets) != len(out):
            raise BipcadError(f"{model.path}: OFFSETS has {len(model.offsets)} offsets for {len(out)} controls")
        if model.turns is not None and len(model.turns) != len(out):
            raise BipcadError(f"{model.path}: OFFSETS has {len(model.turns)} turns for {len(out)} controls")
        out = apply_offsets(apply_turns(out, model.turns), model.offsets)
    return out


def _is_shape(obj) -> bool:
    """A build123d / CadQuery / OCP object (not a list of them)."""
    from bipcad.cad.compat import is_host_shape

    return is_host_shape(obj) or hasattr(obj, "vals") or type(obj).__module__.startswith("OCP")


def _a(noun: str) -> str:
    return f"{'an' if noun[:1].lower() in 'aeiou' else 'a'} {noun}"


def _one_control(c, model, label: str):
    """One control of a model as a Polyhedron: a solid as is; a compound of several
    solids, or a list of pieces, as their union (the Minkowski sum distributes over
    a union, so S(t) is the same; the exact solid decomposes it again)."""
    from bipcad.polyhedron.base import Polyhedron

    if isinstance(c, Polyhedron):
        return _checked(c)
    if isinstance(c, (list, tuple)):
        pieces = [q for x in c for q in _pieces(x, model, label)]
    elif _is_shape(c):
        pieces = _pieces(c, model, label)
    else:
        raise BipcadError(f"{_a(type(c).__name__)} is not a solid (give build123d or CadQuery solids, or "
                          f"bipcad.Polyhedron)")
    if len(pieces) == 1:
        return pieces[0]
    from bipcad.core.manifold import union_arrays

    return Polyhedron.from_internal(*union_arrays([(p.vertices, p.triangles) for p in pieces]), name=label)


def _checked(poly):
    """A Polyhedron a model returned, refused unless its arrays make a sound solid: one
    built by ``Polyhedron(...)`` directly was never validated (inside out, a loop
    reversed, a face off its normal's plane)."""
    from bipcad.polyhedron.soundness import brep_problem

    problem = brep_problem(poly)
    if problem:
        raise BipcadError(f"the Polyhedron it gives is not a sound solid: {problem}; build it with "
                          f"Polyhedron.from_mesh(vertices, triangles) (or bipcad.shapes), which checks it")
    return poly


#: the most triangles a model's curved faces may be estimated to need, per control, before they are
#: tessellated (``bipcad morph/info --max-triangles`` changes it); a finer tessellation than this
#: takes gigabytes (a LINEAR_DEFLECTION of 1e-7 on a part of size 10 asks for about 1e8 triangles)
MAX_TRIANGLES = 2_000_000


def estimated_triangles(shape, linear_deflection=None, angular_deflection=None) -> int:
    """About how many triangles OCCT's mesher makes of ``shape``'s curved faces at these
    deflections (0 when every face is planar): a sphere of radius R needs about
    ``pi R / linear`` triangles for the linear deflection and ``8 pi / angular**2`` for the
    angular one, the finer one counting; R is taken as the bounding-box diagonal, so this
    errs high.

    Parameters
    ----------
    shape : build123d / CadQuery shape or OCP TopoDS_Shape
    linear_deflection, angular_deflection : float, optional
        Model units and radians (default: relative to the shape, and the default angle).

    Returns
    -------
    int : the estimate, 0 without OCP
    """
    import math

    from bipcad.cad.brep import ANGULAR_DEFLECTION, RELATIVE_DEFLECTION, absolute_deflection, as_topods
    from bipcad.cad.compat import downcast

    try:
        from OCP.BRepAdaptor import BRepAdaptor_Surface
        from OCP.GeomAbs import GeomAbs_Plane
        from OCP.TopAbs import TopAbs_FACE
        from OCP.TopExp import TopExp_Explorer
    except ImportError:
        return 0
    s = as_topods(shape)
    curved = 0
    explorer = TopExp_Explorer(s, TopAbs_FACE)
    while explorer.More():
        if BRepAdaptor_Surface(downcast(explorer.Current(), "Face")).GetType() != GeomAbs_Plane:
            curved += 1
        explorer.Next()
    if not curved:
        return 0
    diagonal = absolute_deflection(s, None) / RELATIVE_DEFLECTION
    lin = linear_deflection if linear_deflection is not None else RELATIVE_DEFLECTION * diagonal
    ang = angular_deflection if angular_deflection is not None else ANGULAR_DEFLECTION
    return int(max(math.pi * diagonal / lin, 8 * math.pi / min(ang, math.pi) ** 2))


def _check_work(x, model, label: str) -> None:
    if model.linear_deflection is None and model.angular_deflection is None:
        return  # the defaults are relative to the part: a few hundred triangles per curved face
    n = estimated_triangles(x, model.linear_deflection, model.angular_deflection)
    if n > MAX_TRIANGLES:
        raise BipcadError(f"at {model.tessellation} its curved faces would need about {n:,} triangles "
                          f"(the limit is {MAX_TRIANGLES:,} per control, several GB of memory beyond it); raise "
                          f"LINEAR_DEFLECTION / ANGULAR_DEFLECTION in the model file (or remove them for the "
                          f"defaults), or pass --max-triangles {n} if the machine has the memory")


def _pieces(x, model, label: str) -> list:
    from bipcad.polyhedron.base import Polyhedron

    if isinstance(x, Polyhedron):
        return [_checked(x)]
    if not _is_shape(x):
        raise BipcadError(f"{_a(type(x).__name__)} is not a solid")
    _check_work(x, model, label)  # before the mesher: a runaway tessellation costs gigabytes
    return Polyhedron.from_shape(x, model.linear_deflection, model.angular_deflection, pieces=True, name=label)


@contextlib.contextmanager
def model_errors(path: str, what: str = "the model"):
    """A user's model that fails is reported in one line: which file, what went wrong,
    and for a missing CAD library the command that installs it.

    Parameters
    ----------
    path : str
        The model file, named first in the message.
    what : str
        What ran (``controls()``, an expression), for the message.

    Raises
    ------
    BipcadError
        In place of whatever the block raised (``SystemExit`` and ``KeyboardInterrupt`` included).
    """
    real_exit = os._exit
    os._exit = _no_exit  # os._exit would end bipcad at once, with status 0 and nothing said
    try:
        yield
    except _ModelExit as exc:
        raise BipcadError(f"{path}: {what} called os._exit({exc.code!r}) and gave no result; a model file "
                          f"defines controls() (or components()) returning the solids, and must not exit") from None
    except SystemExit as exc:  # sys.exit() in a model: not the end of bipcad's run
        raise BipcadError(f"{path}: {what} called sys.exit({exc.code!r}); a model file defines controls() (or "
                          f"components()) returning the solids, and must not exit") from None
    except KeyboardInterrupt:  # raised by the model itself (a real Ctrl-C is bipcad.cli.interrupts.Stopped)
        raise BipcadError(f"{path}: {what} raised KeyboardInterrupt; remove it from the model file") from None
    except BipcadError as exc:
        raise BipcadError(f"{path}: {what} failed to run: {exc}") from None
    except MemoryError:  # not the model's mistake in words: the caller says which limit it met
        raise
    except ModuleNotFoundError as exc:
        extra = {"build123d": "'bipcad[build123d]'", "cadquery": "'bipcad[cadquery]'",
                 "OCP": "'bipcad[build123d]' or 'bipcad[cadquery]'"}
        hint = (f" (the model needs {'a CAD kernel' if exc.name == 'OCP' else exc.name}: pip install "
                f"{extra[exc.name]}, or make demo / make test, which install both)" if exc.name in extra else "")
        raise BipcadError(f"{path}: {what} failed to run: no module named {exc.name!r}{hint}") from None
    except Exception as exc:  # the user's model failed: say where, in one line
        raise BipcadError(f"{path}: {what} failed to run ({type(exc).__name__}: {exc})") from None
    finally:
        os._exit = real_exit


class _ModelExit(BaseException):
    """Raised in place of ``os._exit`` while a model runs (a BaseException: the model's own
    ``except Exception`` does not swallow it)."""

    def __init__(self, code):
        super().__init__(code)
        self.code = code


def _no_exit(code=0):
    """``os._exit`` while a model runs in bipcad's process: raises :class:`_ModelExit`.
    (``posix._exit`` called by that name, or a crash, still ends the process: ``bipcad edit``
    runs models in a child process, and reports its end.)"""
    raise _ModelExit(code)

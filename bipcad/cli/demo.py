"""``bipcad demo``: the paper's Fig. 4 (models/fig4.py) written in one folder: its
controls, the saved BIP, the frames and their manifest, the glTF animation, the HTML
viewer and the keyframe sheet."""
from __future__ import annotations

import os

from bipcad.core.errors import BipcadError
from bipcad.io.transactions import Transaction, check_folder
from bipcad.io.registry import model
from bipcad.cli.modelfile import model_errors
from bipcad.cli.morph import sheet_volumes, write_frames, write_views
from bipcad.cli.parser import parse_times
from bipcad.cli.wording import describe_kind

__all__ = ["cmd_demo"]


def cmd_demo(args) -> int:
    """``bipcad demo``: Fig. 4's morph, built once (its ExactBIP too: the half-torus is not
    convex), and everything written from it into ``-o``.

    Parameters
    ----------
    args : argparse.Namespace
        ``output``, ``t``, ``format``, ``jobs``, ``force``, ``quiet``.

    Returns
    -------
    int : the exit status, 0
    """
    from bipcad.minkowski.bip import BIP
    fig4 = model("demo")  # models/fig4.py, registered in pyproject.toml

    times = parse_times(args.t)
    check_folder(args.output, "-o")
    save = os.path.join(args.output, "demo.bip")
    views = {"glb": os.path.join(args.output, "demo.glb"), "html": os.path.join(args.output, "demo.html"),
             "sheet": os.path.join(args.output, "demo-sheet.png")}
    if not args.force:
        _refuse_existing((save, *views.values(), *_frame_paths(args, times)))
    cores = os.cpu_count() or 1
    args.jobs = max(1, min(args.jobs, len(times), cores))
    with Transaction(force=args.force) as txn:
        txn.folder(args.output)
        with model_errors("demo", "its model (models/fig4.py, build123d)"):
            controls = fig4.fig4_controls()
        bip = BIP.build(controls)
        exact = None
        if not bip.exact:  # the half-torus is not convex: the frames are the exact solids
            from bipcad.exact.exact_bip import ExactBIP

            exact = ExactBIP.build(bip.controls, bip.basis)
        names = [os.path.join(args.output, f"control_{i}_{c.name}.stl") for i, c in enumerate(controls)]
        if not args.force:
            _refuse_existing(names)
        for c, path in zip(controls, names):
            c.to_trimesh().export(txn.stage(path))
        bip.save(txn.stage(save))
        written = write_views(bip, views["glb"], views["html"], txn=txn)
        done = write_frames(exact if exact is not None else bip, times, args.output, "frame", args, txn)
        written += write_views(bip, sheet=views["sheet"], txn=txn, volumes=sheet_volumes(done, exact, times))
        txn.commit()
    _report(args, controls, bip, exact, done, save, written)
    return 0


def _frame_paths(args, times) -> list[str]:
    """The demo's frame files for ``times`` and their manifest, in ``-o``."""
    from bipcad.export.frames import frame_name, manifest_name

    names = [frame_name("frame", i, float(t), args.format) for i, t in enumerate(times)]
    return [os.path.join(args.output, n) for n in (*names, manifest_name("frame"))]


def _refuse_existing(paths) -> None:
    """Without ``--force``: none of ``paths`` may be there already."""
    for path in paths:
        if os.path.lexists(path):
            raise BipcadError(f"{path} already exists; pass --force to overwrite the demo output")


def _report(args, controls, bip, exact, done, save, written) -> None:
    """What the demo wrote, where, and how to look at it."""
    names = done["files"]
    print(f"demo: the paper's Fig. 4, a cubic BIP of {len(controls)} controls "
          f"({' -> '.join(c.name for c in controls)}; models/fig4.py)")
    print(f"built {bip!r} in {bip.build_seconds * 1e3:.1f} ms" +
          (f"; {exact!r} in {exact.build_seconds * 1e3:.1f} ms" if exact is not None else ""))
    print(f"frames  : {len(names)} {args.format.upper()} files in {os.path.abspath(args.output)} "
          f"({os.path.basename(names[0])} ...); {describe_kind(bip)}")
    print(f"manifest: {os.path.abspath(done['manifest'])}")
    print("controls: control_*.stl in the same folder")
    print(f"BIP     : {os.path.abspath(save)} (bipcad info {save})")
    for kind, path in written:
        print(f"{kind:<8}: {path}" + ("  (the AGREL display surface, animated on the GPU)" if kind != "sheet" and
                                      not bip.exact else ""))

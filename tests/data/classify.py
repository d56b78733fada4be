"""Independent classification of the corpus: trimesh's reading (welded by position),
its closed / oriented / volume checks, body count, plus two checks of our own that
trimesh lacks: triangles whose interiors cross, and the winding number just inside
and just outside every triangle (1 and 0 for a valid solid; 2 where bodies overlap
or nest with the same orientation).  Nothing here uses bipcad.  Rewrites
corpus.json next to this file (meshes/ and the openscad renders of scad/):

    .venv/bin/python tests/data/classify.py
"""
import json, os, sys, warnings
import numpy as np
import trimesh

HERE = os.path.dirname(os.path.abspath(__file__))


def reading(path):
    """trimesh's reading, positions only (UV/normal seams do not split vertices), welded."""
    m = trimesh.load(path, force="mesh", process=True)
    m = trimesh.Trimesh(np.asarray(m.vertices, float), np.asarray(m.faces), process=True)
    m.merge_vertices()
    return m


def winding(points, tris):
    """Generalised winding number of a triangle soup at points (van Oosterom-Strackee)."""
    out = np.zeros(len(points))
    for s in range(0, len(points), 256):
        p = points[s:s + 256, None, :]
        a, b, c = tris[None, :, 0] - p, tris[None, :, 1] - p, tris[None, :, 2] - p
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        det = np.einsum("ijk,ijk->ij", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("ijk,ijk->ij", a, b) * lc + np.einsum("ijk,ijk->ij", b, c) * la
               + np.einsum("ijk,ijk->ij", c, a) * lb)
        out[s:s + 256] = 2 * np.arctan2(det, den).sum(axis=1) / (4 * np.pi)
    return out


def winding_check(m):
    """Points just inside / outside each triangle: a valid solid has winding 1 / 0 there.
    Returns the number of triangles where that fails."""
    tris = m.triangles
    area = m.area_faces
    ok = area > 1e-12 * m.scale ** 2
    cen = tris.mean(axis=1)[ok]
    n = m.face_normals[ok]
    # offset: small against the model (a slit 2e-4 wide in a 300-long part is real
    # geometry) and against the triangle's own height (slivers)
    longest = np.linalg.norm(tris - np.roll(tris, 1, axis=1), axis=2).max(axis=1)[ok]
    eps = np.minimum(1e-8 * m.scale, 0.05 * 2 * area[ok] / longest)[:, None]
    w_in = winding(cen - eps * n, tris)
    w_out = winding(cen + eps * n, tris)
    bad = (np.abs(w_in - 1) > 0.05) | (np.abs(w_out) > 0.05)
    return int(bad.sum()), w_in, w_out


def crossing_pairs(m, limit=5):
    """Pairs of triangles sharing no edge whose interiors cross (an edge of one passes
    strictly through the other).  A strict test: touching is not crossing."""
    import rtree
    v, f = m.vertices, m.faces
    tris = v[f]
    lo, hi = tris.min(axis=1), tris.max(axis=1)
    pad = 1e-9 * m.scale
    idx = rtree.index.Index(((i, (*lo[i] - pad, *hi[i] + pad), None) for i in range(len(f))),
                            properties=rtree.index.Property(dimension=3))
    pairs = []
    for i in range(len(f)):
        for j in idx.intersection((*lo[i] - pad, *hi[i] + pad)):
            if j > i and len(set(f[i]) & set(f[j])) < 2:
                pairs.append((i, j))
    if not pairs:
        return []
    pairs = np.array(pairs)
    found = []
    eps = 1e-9 * m.scale
    for (A, B) in ((pairs[:, 0], pairs[:, 1]), (pairs[:, 1], pairs[:, 0])):
        ta, tb = tris[A], tris[B]
        nb = np.cross(tb[:, 1] - tb[:, 0], tb[:, 2] - tb[:, 0])
        nbl = np.linalg.norm(nb, axis=1)
        good = nbl > 0
        nb[good] /= nbl[good, None]
        for e in range(3):
            p, q = ta[:, e], ta[:, (e + 1) % 3]
            dp = np.einsum("ij,ij->i", p - tb[:, 0], nb)
            dq = np.einsum("ij,ij->i", q - tb[:, 0], nb)
            cross = good & (((dp > eps) & (dq < -eps)) | ((dp < -eps) & (dq > eps)))
            t = np.where(cross, dp / np.where(cross, dp - dq, 1), 0)
            x = p + t[:, None] * (q - p)
            # strictly inside triangle B: the three sub-areas all positive beyond eps
            inside = cross.copy()
            for k in range(3):
                u, w = tb[:, k], tb[:, (k + 1) % 3]
                s = np.einsum("ij,ij->i", np.cross(w - u, x - u), nb)
                inside &= s > eps * np.linalg.norm(w - u, axis=1)
            for r in np.flatnonzero(inside):
                found.append((int(A[r]), int(B[r])))
                if len(found) >= limit:
                    return found
    return found


def classify(path):
    info = {"path": os.path.relpath(path, HERE).replace(os.sep, "/")}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = reading(path)
    except Exception as exc:
        info.update(expect="refused", why=f"unreadable ({type(exc).__name__})", volume=None, bodies=0,
                    nonconvex=False, triangles=0)
        return info, {}
    checks = {"watertight": bool(m.is_watertight), "winding_consistent": bool(m.is_winding_consistent),
              "is_volume": bool(m.is_volume)}
    info["triangles"] = int(len(m.faces))
    try:
        info["bodies"] = int(len(m.split(only_watertight=False))) if len(m.faces) else 0
    except Exception:
        info["bodies"] = -1
    info["nonconvex"] = bool(len(m.faces) and not m.is_convex)
    info["volume"] = None
    why = None
    dropped = 0
    tjunctions = 0
    if len(m.faces) and not m.is_watertight:
        # zero-area triangles (repeated or collinear vertices) are no part of the surface
        keep = m.area_faces > 1e-12 * m.scale ** 2
        if not keep.all():
            rest = trimesh.Trimesh(m.vertices, m.faces[keep], process=True)
            if rest.is_watertight:  # the rest is closed without them
                dropped = int((~keep).sum())
                m = rest
            else:
                # closed only through them (T-junctions): no edge is open, and every edge
                # on more than two triangles is on exactly two of positive area
                edges = np.sort(m.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
                good = np.repeat(keep, 3)
                u, inv, cnt = np.unique(edges, axis=0, return_inverse=True, return_counts=True)
                cnt_good = np.bincount(inv.ravel(), weights=good, minlength=len(u))
                real = u[:, 0] != u[:, 1]
                if not (real & (cnt == 1)).any() and (cnt_good[real & (cnt > 2)] == 2).all():
                    tjunctions = int((~keep).sum())
                    m = trimesh.Trimesh(m.vertices, m.faces[keep], process=False)
            if dropped or tjunctions:
                info["triangles"] = int(len(m.faces))
                info["bodies"] = int(len(m.split(only_watertight=False)))
    if len(m.faces) == 0:
        why = "no triangles"
    elif not m.is_watertight and not tjunctions:
        open_edges = len(trimesh.grouping.group_rows(m.edges_sorted, require_count=1))
        counts = np.unique(m.edges_sorted, axis=0, return_counts=True)[1]
        multi = int((counts > 2).sum())
        parts = ([f"{open_edges} boundary edges"] if open_edges else []) + \
                ([f"{multi} edges on more than two triangles"] if multi else [])
        why = ("not closed: " if open_edges else "non-manifold: ") + ", ".join(parts or ["odd edge use"])
    elif not m.is_winding_consistent and not tjunctions:  # (the winding check below covers T-junctions)
        why = "inconsistent orientation"
    else:
        vol = float(m.volume)
        if abs(vol) <= 1e-9 * m.area * m.scale:
            why = "zero volume"
        else:
            if vol < 0:
                m.invert()
            nbad, _, _ = winding_check(m)
            crossing = crossing_pairs(m)
            checks["winding_failures"] = nbad
            checks["crossing_pairs"] = crossing
            if crossing:
                why = f"self-intersecting (triangles {crossing[0][0]} and {crossing[0][1]} cross)"
            elif nbad:
                _, w_in, w_out = winding_check(m)
                w_in, w_out = np.round(w_in), np.round(w_out)
                kinds = []
                if (w_in > 1).any():
                    kinds.append(f"{int((w_in > 1).sum())} triangles inside another body of the same orientation "
                                 "(winding 2): nested or overlapping bodies")
                if ((w_in == w_out) & (w_in <= 1)).any():
                    kinds.append(f"{int(((w_in == w_out) & (w_in <= 1)).sum())} triangles with the same side on "
                                 "both faces (winding equal across): double or dangling faces")
                if ((w_in < w_out) & (w_in <= 1)).any():
                    kinds.append(f"{int(((w_in < w_out) & (w_in <= 1)).sum())} triangles folded back against "
                                 "the solid (winding rises across them)")
                why = "; ".join(kinds) or f"winding number wrong next to {nbad} triangles"
            else:
                info["volume"] = abs(vol)
    info["expect"] = "refused" if why else "valid"
    info["why"] = why or ("closed oriented manifold" + (f", {info['bodies']} disjoint bodies" if info["bodies"] > 1 else "")
                          + (f", once {dropped} zero-area triangles are dropped" if dropped else "")
                          + (f", closed through {tjunctions} zero-area triangles (T-junctions)" if tjunctions else ""))
    return info, checks


# Files trimesh misreads, so its reading is no reference: classified by hand, checked by
# test_corpus.py against the file's own polygons ("reference": "polygons")
BY_HAND = {
    "wallhole.obj": {
        "expect": "valid",
        "why": ("closed oriented manifold, read as written: its face lines continue with a backslash and its "
                "polygons are non-convex (trimesh joins neither, so its reading has open and overlapping faces)"),
        "volume": 1000.0 - 10 * 5 * 2 + 100 * 5 / 3, "bodies": 1, "reference": "polygons"},
}

NOTES = {
    # what the file is, seen by opening it (the automatic checks above give "why")
    "20mm-xyz-cube.stl": "XYZ calibration cube with embossed letters",
    "plate_holes.STL": "CAD plate with through holes (genus 5), inch-sized in mm",
    "featuretype.STL": "CAD part (genus 9)",
    "idler_riser.STL": "CAD part (genus 3)",
    "angle_block.STL": "CAD angle block",
    "octagonal_pocket.stl": "CAD part in metres (volume 2.5e-4)",
    "large_block.STL": "a 4572 x 305 x 2438 box (volume 3e9)",
    "ico4uv.obj": "icosphere whose UV seams split vertices (welded by position)",
    "cube_blender_uv.ply": "cube whose UV seams split vertices",
    "busted.STL": "named busted in trimesh's tests, but closed and consistent",
    "comments.off": "OFF with comments",
    "soup.stl": "100 unconnected triangles",
    "teapot.stl": "the Utah teapot, open (64 boundary edges), 4 parts",
    "shared.STL": "two cubes sharing one edge",
    "joined_tetrahedra.obj": "open tetrahedra sharing edges (edges on 4 triangles)",
    "multibody.stl": "two closed bodies, orientation inconsistent",
    "rabbit.obj": "9 closed bodies passing through each other",
    "wallhole.obj": ("a 10 mm cube with a 5 x 2 slot through it and a pyramid (apex (5, 15, -5)) on one side: "
                     "volume by hand 10^3 - 10*5*2 + 10^2*5/3; 13 polygon faces of up to 11 vertices"),
    "plane.ply": "a flat square",
    "suzanne.ply": "Blender's monkey: 3 parts, open (42 boundary edges)",
    "empty.stl": "an STL with no triangles",
    "far-out-ring.off": "a ring about 1200 from the origin",
    "far-out-ring.3mf": "the same ring as 3MF",
    "issue1580-zero-area-triangle.stl": "closed cube with a zero-area triangle",
    "issue1580-back-to-back.stl": "a closed solid plus two zero-area (collinear) triangles on one of its edges",
    "issue1580-back-to-back2.stl": "the same solid, closed, no flap",
    "issue945e.stl": "closed through zero-area triangles, but two small triangles in the plane x=3 are folded back over their neighbours",
    "cubes-touching.stl": "two cubes touching along an edge",
    "nonmanifold.stl": "unit cube with one triangle missing",
    "single-triangle.stl": "one triangle",
    "unparseable.stl": "ASCII STL whose vertex lines are broken by long runs of blanks",
    "invalidvertex.stl": "ASCII STL with a vertex '0 0 blah'",
    "empty2.stl": "ASCII STL with no facets",
    "example012.stl": "OpenSCAD's example012 import part",
    "example016.stl": "OpenSCAD's example016 import part: two bodies",
    "Havocglass8_left.obj": "non-convex part from manifold's boolean tests, ~1e4 from the origin",
    "Cray_left.obj": "hollow box: outer shell and an inward-facing cavity shell, coordinates 25400",
    "Offset2.obj": "45 separate closed bodies",
    "hull-body.obj": "3 disjoint copies of one body",
    "Generic_Twin_7863.1.t0_right.obj": "two closed bodies that cross",
    "openscad-nonmanifold-crash.obj": "bodies and flaps glued along edges",
    "boxNotManifold.obj": "box, not closed (4 boundary edges)",
    "cube_with_hole.obj": "slicer test: cube with a square through hole",
    "cube_with_concave_hole.obj": "slicer test: cube with an L-shaped hole",
    "sloping_hole.obj": "slicer test: block with a sloping hole",
    "two_hollow_squares.obj": "two separate square tubes",
    "Prusa.stl": "flat lettering, 3 high (genus 0)",
    "A.obj": "a solid of genus 2 about 500 from the origin",
    "20mmbox-CRLF.stl": "ASCII STL with CRLF line ends",
    "extruder_idler.obj": "a part with two small closed bodies inside it (winding number 2 there)",
    "simplification.obj": "an open surface patch",
    # STL exports of CAD libraries' example scripts (generators/, README.md)
    "pillow_block.stl": "build123d example: filleted plate with a counterbored bore and four counterbored screw holes",
    "handle.stl": "build123d example: multi-section sweep (circle to filleted rectangle) along a spline",
    "pegboard_j_hook.stl": "build123d example: pegboard hook, a circle swept along a path of lines and arcs, cut flat",
    "key_cap.stl": "build123d example: tapered, sphere-dished, filleted, hollowed key cap with ribs and stem",
    "vase.stl": "build123d example: revolved spline profile, shelled open at the top, filleted",
    "tea_cup.stl": "build123d example: revolved, shelled cup with a swept handle",
    "loft.stl": "build123d example: loft through 11 circles, shelled open at both ends",
    "Ex018_Making_Lofts.stl": "CadQuery example: plate with a loft from a circle to a rectangle",
    "Ex019_Counter_Sunk_Holes.stl": "CadQuery example: plate with four countersunk through holes",
    "Ex025_Swept_Helix.stl": "CadQuery example: trapezoid swept along a helix (six turns)",
    "cq_parametric_enclosure.stl": "CadQuery docs example: filleted box enclosure with screw posts and its lid (2 bodies)",
    "cq_cycloidal_gear.stl": "CadQuery docs example: cycloidal gear profile twist-extruded 90 degrees, bored",
}


def render_scad(path, out_dir):
    """openscad's own (binary) STL export of a .scad file."""
    import subprocess
    stl = os.path.join(out_dir, os.path.basename(path)[:-5] + ".stl")
    subprocess.run(["openscad", "--export-format", "binstl", "-o", stl, path], check=True, capture_output=True, timeout=120)
    return stl


def main():
    import tempfile
    entries = []
    meshes = sorted(os.path.join(dp, f) for dp, _, fs in os.walk(os.path.join(HERE, "meshes")) for f in fs)
    for p in meshes:
        info, checks = classify(p)
        note = NOTES.get(os.path.basename(p))
        if note:
            info["note"] = note
        info.update(BY_HAND.get(os.path.basename(p), {}))
        entries.append({k: info[k] for k in ("path", "expect", "why", "volume", "bodies", "nonconvex",
                                              "triangles", "reference", "note") if k in info})
        print(info["path"], info["expect"], info["why"], checks.get("crossing_pairs", ""), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        for p in sorted(os.path.join(HERE, "scad", f) for f in os.listdir(os.path.join(HERE, "scad"))):
            info, checks = classify(render_scad(p, tmp))
            info["path"] = os.path.relpath(p, HERE).replace(os.sep, "/")
            info["why"] = "openscad's render: " + info["why"]
            entries.append({k: info[k] for k in ("path", "expect", "why", "volume", "bodies", "nonconvex",
                                                  "triangles")})
            print(info["path"], info["expect"], info["why"], flush=True)
    with open(os.path.join(HERE, "corpus.json"), "w") as f:
        json.dump(entries, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()

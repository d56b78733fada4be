// ---- bipcad: how the library draws S(t) (the paper's section 3 animation) ----
// (a) the Bernstein weights of t, (b) each control point scaled by its weight,
// (c) each vertex the sum of its referenced scaled points.
// Every name below starts with the module's name (BIPNAME), so libraries with
// different module names can be used together in one design.

function BIPNAME_choose(n, k) = k == 0 ? 1 : BIPNAME_choose(n, k - 1) * (n - k + 1) / k;

// Bernstein weights B_i(t), i = 0..degree
function BIPNAME_weights(t) =
    [for (i = [0:BIPNAME_degree]) BIPNAME_choose(BIPNAME_degree, i) * pow(t, i) * pow(1 - t, BIPNAME_degree - i)];

function BIPNAME_vsum(v, i = 0) = i >= len(v) ? [0, 0, 0] : v[i] + BIPNAME_vsum(v, i + 1);

// OpenSCAD snaps polyhedron points to a grid of 2^-20 model units; points are made
// 2^10 times larger and the solid scaled back, so the snap costs 1e-9, not 1e-6, of the size
BIPNAME_grid_scale = 1024;

// the vertices of one convex BIP (a combination of pieces) with weights w, at BIPNAME_grid_scale:
// per vertex, the sum over controls of weight x referenced point of that control's piece
function BIPNAME_combo_points(combo, w) =
    [for (tu = combo[1])
        BIPNAME_grid_scale * BIPNAME_vsum([for (k = [0:BIPNAME_degree])
                                              w[k] * BIPNAME_piece_points[k][combo[0][k]][tu[k]]])];

// the convex hull of points: OpenSCAD's hull() of the points alone (one face listing every
// point; hull() reads only the points) is exact and needs no faces
module BIPNAME_hull(p) hull() polyhedron(points = p, faces = [[for (i = [0:len(p) - 1]) i]]);

// a convex BIP is the convex hull of its vertices
module BIPNAME_combo(combo, w) BIPNAME_hull(BIPNAME_combo_points(combo, w));

// the points of one convex polygon of a plateau's region, sum_k w_k polys[k] (2D): every sum
// of one point of each control's polygon
function BIPNAME_polygon_sum(polys, w, k = 0) =
    k >= len(polys) ? [[0, 0]]
                    : [for (p = BIPNAME_polygon_sum(polys, w, k + 1)) for (q = polys[k]) w[k] * q + p];

// one convex hull of a plateau's slab, at BIPNAME_grid_scale: the polygon sum_k w_k G_k in the
// plane normal . x = w . heights and the same polygon moved down (along -normal) by w . depths
module BIPNAME_slab(slab, w) {
    pl = BIPNAME_plateaus[slab[0]];
    e = pl[0];
    top = w * pl[1];
    depth = w * pl[2];
    q = BIPNAME_polygon_sum([for (k = [0:BIPNAME_degree]) pl[3][k][slab[1][k]]], w);
    BIPNAME_hull([for (x = q) for (h = [top - depth, top])
                     BIPNAME_grid_scale * (x[0] * e[0] + x[1] * e[1] + h * e[2])]);
}

// the union of the convex solids under a node of BIPNAME_tree (a leaf: an index into
// BIPNAME_combos, or past its end into BIPNAME_slabs).
// Nested unions of neighbours: OpenSCAD's CGAL union of near pieces first is about 1.6 times
// faster (and smaller in memory) than one union of them all
module BIPNAME_union(node, w)
    if (is_num(node)) {
        if (node < len(BIPNAME_combos)) BIPNAME_combo(BIPNAME_combos[node], w);
        else BIPNAME_slab(BIPNAME_slabs[node - len(BIPNAME_combos)], w);
    }
    else union() for (child = node) BIPNAME_union(child, w);

// control k, as the closed mesh of the control itself
module BIPNAME_control(k)
    scale(1 / BIPNAME_grid_scale)
        polyhedron(points = BIPNAME_grid_scale * BIPNAME_control_points[k], faces = BIPNAME_control_faces[k],
                   convexity = BIPNAME_convexity);

module BIPNAME_controls(spacing)
    for (k = [0:BIPNAME_degree]) translate([k * spacing, 0, 0]) BIPNAME_control(k);

// S(t) for t in [0, 1], exactly (the union of the convex BIPs, and of the plateau slabs of a
// library of the combinations that reach the boundary): at the ends the first or
// last control itself. show_controls: draw the controls instead, control k moved by k * spacing in x.
module BIPNAME(t = 0.5, show_controls = false, spacing = BIPNAME_default_spacing) {
    tt = min(max(t, 0), 1);
    if (show_controls) BIPNAME_controls(spacing);
    else if (tt <= 0) BIPNAME_control(0);
    else if (tt >= 1) BIPNAME_control(BIPNAME_degree);
    else {
        w = BIPNAME_weights(tt);
        scale(1 / BIPNAME_grid_scale) BIPNAME_union(BIPNAME_tree, w);
    }
}

// The paper's AGREL surface of S(t): one polyhedron() whose vertices move with t, instant
// to draw in preview (F5). For convex controls it is the exact S(t); for non-convex
// controls it is a display surface (what it shows outermost is the boundary of S(t)), not
// a solid: render (F6) and export the exact BIPNAME(t).
module BIPNAME_preview(t = 0.5, show_controls = false, spacing = BIPNAME_default_spacing) {
    tt = min(max(t, 0), 1);
    if (show_controls) BIPNAME_controls(spacing);
    else {
        w = BIPNAME_weights(tt);
        polyhedron(points = [for (tu = BIPNAME_surface_tuples)
                                BIPNAME_vsum([for (k = [0:BIPNAME_degree]) w[k] * BIPNAME_control_points[k][tu[k]]])],
                   faces = BIPNAME_surface_faces, convexity = BIPNAME_convexity);
    }
}

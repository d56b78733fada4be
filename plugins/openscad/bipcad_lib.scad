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

// a convex BIP is the convex hull of its vertices: OpenSCAD's hull() of the points alone
// (one face listing every point; hull() reads only the points) is exact and needs no faces
module BIPNAME_combo(combo, w) {
    p = BIPNAME_combo_points(combo, w);
    hull() polyhedron(points = p, faces = [[for (i = [0:len(p) - 1]) i]]);
}

// the union of the convex BIPs under a node of BIPNAME_tree (a leaf: an index into BIPNAME_combos).
// Nested unions of neighbours: OpenSCAD's CGAL union of near pieces first is about 1.6 times
// faster (and smaller in memory) than one union of them all
module BIPNAME_union(node, w)
    if (is_num(node)) BIPNAME_combo(BIPNAME_combos[node], w);
    else union() for (child = node) BIPNAME_union(child, w);

// control k, as the closed mesh of the control itself
module BIPNAME_control(k)
    scale(1 / BIPNAME_grid_scale)
        polyhedron(points = BIPNAME_grid_scale * BIPNAME_control_points[k], faces = BIPNAME_control_faces[k],
                   convexity = BIPNAME_convexity);

module BIPNAME_controls(spacing)
    for (k = [0:BIPNAME_degree]) translate([k * spacing, 0, 0]) BIPNAME_control(k);

// S(t) for t in [0, 1], exactly (the union of the convex BIPs): at the ends the first or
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

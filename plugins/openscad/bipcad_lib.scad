// ---- bipcad: how the library draws S(t) (the paper's section 3 animation) ----
// (a) the Bernstein weights of t, (b) each control point scaled by its weight,
// (c) each vertex the sum of its referenced scaled points. Faces are fixed lists.

function bip_choose(n, k) = k == 0 ? 1 : bip_choose(n, k - 1) * (n - k + 1) / k;

// Bernstein weights B_i(t), i = 0..degree
function bip_weights(t) =
    [for (i = [0:bip_degree]) bip_choose(bip_degree, i) * pow(t, i) * pow(1 - t, bip_degree - i)];

function bip_vsum(v, i = 0) = i >= len(v) ? [0, 0, 0] : v[i] + bip_vsum(v, i + 1);

// one BIP vertex: sum over controls of weight x referenced point of that control's piece
function bip_vertex(w, pieces, tuple) =
    bip_vsum([for (k = [0:bip_degree]) w[k] * bip_piece_points[k][pieces[k]][tuple[k]]]);

// OpenSCAD snaps polyhedron points to a grid of 2^-20 model units; points are made
// 2^10 times larger and the solid scaled back, so the snap costs 1e-9, not 1e-6, of the size
bip_grid_scale = 1024;

// the convex BIP of one combination of pieces, evaluated with weights w (at bip_grid_scale)
module bip_combo(combo, w)
    polyhedron(points = [for (tu = combo[1]) bip_grid_scale * bip_vertex(w, combo[0], tu)], faces = combo[2],
               convexity = 2);

// control k, as the union of its convex pieces
module bip_control(k)
    scale(1 / bip_grid_scale) union() for (p = [0:len(bip_piece_points[k]) - 1])
        polyhedron(points = bip_grid_scale * bip_piece_points[k][p], faces = bip_piece_faces[k][p], convexity = 2);

// S(t) for t in [0, 1]: at the ends the first or last control itself
module bip(t = 0.5) {
    tt = min(max(t, 0), 1);
    if (show_controls)
        for (k = [0:bip_degree]) translate([k * control_spacing, 0, 0]) bip_control(k);
    else if (tt <= 0) bip_control(0);
    else if (tt >= 1) bip_control(bip_degree);
    else {
        w = bip_weights(tt);
        scale(1 / bip_grid_scale) union() for (c = bip_combos) bip_combo(c, w);
    }
}

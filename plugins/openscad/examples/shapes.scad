// Example control set for bipcad: `use` this file and call a module, or let bipcad do it:
//   bipcad morph 'shapes.scad:block(3,1,1)' 'shapes.scad:ball(1)' \
//                'shapes.scad:spike(1,2)' 'shapes.scad:ell(2,0.6,1)' -t 0:1:11 -o frames --scad bip.scad
// then open bip-demo.scad (View > Animate), or `use <bip.scad>` and call bip(t) in your own file.

// A block of the given size, centred on the origin.
module block(x = 2, y = 1, z = 1) cube([x, y, z], center = true);

// A ball (a polyhedral sphere: $fn facets around).
module ball(r = 1) sphere(r = r, $fn = 16);

// A cone standing on the z = 0 plane.
module spike(r = 1, h = 2) cylinder(r1 = r, r2 = 0, h = h, $fn = 16);

// An L-shaped prism (not convex): bipcad cuts it into convex pieces.
module ell(size = 2, thickness = 0.6, depth = 1)
    linear_extrude(height = depth)
        polygon([[0, 0], [size, 0], [size, thickness], [thickness, thickness], [thickness, size], [0, size]]);

block();

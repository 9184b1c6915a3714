//! Geometry tests of the lines against independent computations (analytic shapes, a BVH).

use super::*;
use crate::mesh::bvh::Bvh;
use crate::mesh::shapes::{cuboid, icosphere, torus};
use crate::view::orient::{Camera, ModelFrame, ViewAngles};
use crate::view::outline::{point_segment, silhouette};
use crate::view::project::{project_triangles, Projection};
use glam::Vec3;

/// The contours of `mesh` seen from `view` at `scale` (hidden lines removed, no silhouette
/// merge), with the projector.
fn contours_of(mesh: &Mesh, up: DVec3, view: ViewAngles, scale: f64) -> (Vec<Vec<DVec2>>, Projector) {
    contours_with(mesh, up, view, scale, &LinesOptions { style: Style::Grid, ..LinesOptions::default() })
}

/// As [`contours_of`], drawn with `options`.
fn contours_with(
    mesh: &Mesh,
    up: DVec3,
    view: ViewAngles,
    scale: f64,
    options: &LinesOptions,
) -> (Vec<Vec<DVec2>>, Projector) {
    let frame = ModelFrame::with_up(DVec3::ZERO, 40.0, up);
    let projector = Projector::new(Camera::new(&frame, view), Projection::Orthographic, scale).unwrap();
    (drawn_with(mesh, up, view, scale, options).accents, projector)
}

/// Everything [`draw`] gives for `mesh` seen from `view` at `scale` with `options` (no
/// silhouette, no wireframe).
fn drawn_with(mesh: &Mesh, up: DVec3, view: ViewAngles, scale: f64, options: &LinesOptions) -> DrawnLines {
    let frame = ModelFrame::with_up(DVec3::ZERO, 40.0, up);
    let projector = Projector::new(Camera::new(&frame, view), Projection::Orthographic, scale).unwrap();
    let hidden = HiddenOptions::default();
    let depth = DepthBuffer::build(&project_triangles(mesh, &projector), &hidden).unwrap();
    let input = LineInputs {
        triangles: mesh,
        projector: &projector,
        depth: &depth,
        hidden: &hidden,
        up,
        silhouette: &[],
        wireframe: &[],
    };
    draw(&input, options).unwrap()
}

fn distance_to_lines(p: DVec2, lines: &[Vec<DVec2>]) -> f64 {
    lines.iter().flat_map(|l| l.windows(2)).map(|w| point_segment(p, w[0], w[1]).0).fold(f64::INFINITY, f64::min)
}

fn front() -> ViewAngles {
    ViewAngles { az: 0.0, el: 0.0, roll: 0.0 }
}

#[test]
fn a_spheres_contour_is_one_circle_at_its_silhouette() {
    let (lines, _) = contours_of(&icosphere(4, 10.0), DVec3::Y, front(), 5.0);
    assert_eq!(lines.len(), 1, "one chain");
    let c = &lines[0];
    assert!(c[0].distance(*c.last().unwrap()) < 1e-6, "closed");
    // The silhouette circle has plate radius 50; the interpolated contour lies on the facets,
    // within their sag (0.2 % at subdivision 4) inside the sphere.
    for p in c {
        assert!((p.length() - 50.0).abs() < 0.25, "{p} at radius {}", p.length());
    }
    let length = polyline_length(c);
    assert!((length - 100.0 * std::f64::consts::PI).abs() < 0.01 * 100.0 * std::f64::consts::PI, "{length}");
}

/// A box in front of a bigger one, seen from the front: the front box's outline is drawn whole,
/// the back box's outline everywhere but where the front box hides it.
#[test]
fn a_box_in_front_of_a_box_hides_the_back_ones_contour() {
    let mut mesh = cuboid(Vec3::new(-10.0, -10.0, -10.0), Vec3::new(10.0, 10.0, 0.0), 8);
    let front_box = cuboid(Vec3::new(0.0, -4.0, 5.0), Vec3::new(15.0, 4.0, 10.0), 6);
    let base = mesh.points.len() as u32;
    mesh.points.extend(&front_box.points);
    mesh.faces.extend(front_box.faces.iter().map(|f| f.map(|i| i + base)));
    mesh.recompute_normals();
    let (lines, _) = contours_of(&mesh, DVec3::Y, front(), 3.0);
    // View rectangles (y down is −model y; both boxes are symmetric in y).
    let back = [-30.0, -30.0, 30.0, 30.0];
    let near = [0.0, -12.0, 45.0, 12.0];
    let on_border = |p: DVec2, r: [f64; 4], tol: f64| {
        let inside = p.x >= r[0] - tol && p.x <= r[2] + tol && p.y >= r[1] - tol && p.y <= r[3] + tol;
        let d = (p.x - r[0]).abs().min((p.x - r[2]).abs()).min((p.y - r[1]).abs()).min((p.y - r[3]).abs());
        inside && d <= tol
    };
    let strictly_inside =
        |p: DVec2, r: [f64; 4], m: f64| p.x > r[0] + m && p.x < r[2] - m && p.y > r[1] + m && p.y < r[3] - m;
    for p in lines.iter().flatten() {
        assert!(on_border(*p, near, 0.2) || on_border(*p, back, 0.2), "{p} is on neither outline");
        assert!(!strictly_inside(*p, near, 0.5) || on_border(*p, near, 0.2), "{p}: hidden behind the front box");
    }
    let perimeter = |r: [f64; 4]| -> Vec<DVec2> {
        let c = [DVec2::new(r[0], r[1]), DVec2::new(r[2], r[1]), DVec2::new(r[2], r[3]), DVec2::new(r[0], r[3])];
        (0..4)
            .flat_map(|k| {
                let (a, b) = (c[k], c[(k + 1) % 4]);
                let n = (a.distance(b) / 0.5) as usize;
                (0..n).map(move |i| a.lerp(b, (i as f64 + 0.5) / n as f64))
            })
            .collect()
    };
    for p in perimeter(near) {
        assert!(distance_to_lines(p, &lines) < 0.3, "front outline missing at {p}");
    }
    let mut hidden = 0;
    for p in perimeter(back) {
        if strictly_inside(p, near, 0.5) {
            hidden += 1;
            assert!(distance_to_lines(p, &lines) > 0.4, "hidden back outline drawn at {p}");
        } else if strictly_inside(p, near, -0.5) {
            // Within half a millimetre of the front box's edge: either way.
        } else {
            assert!(distance_to_lines(p, &lines) < 0.3, "back outline missing at {p}");
        }
    }
    // The back box's right side loses the 24 mm behind the front box (23 mm of it more than
    // 0.5 mm inside).
    assert!((hidden as f64 * 0.5 - 23.0).abs() <= 1.0, "{hidden} hidden samples");
}

/// A torus seen from 30° above its equator: every contour point lies on the analytic contour
/// (n·v = 0 on the exact torus), and the visible parts of the analytic contour — found with
/// rays through a BVH — are drawn, including the inner arcs on the far side of the hole.
#[test]
fn a_torus_seen_from_its_side_shows_its_inner_contour_arcs() {
    let (big, small) = (20.0f64, 6.0f64);
    let mesh = torus(160, 64, big as f32, small as f32);
    let view = ViewAngles { az: 0.0, el: 30.0, roll: 0.0 };
    let (lines, projector) = contours_of(&mesh, DVec3::Z, view, 2.0);
    let v = projector.camera.eye;
    // The analytic contour: for each u, the two tube angles w with n·v = 0.
    let bvh = Bvh::build(&mesh);
    let (mut inner_total, mut inner_drawn, mut outer_total, mut outer_drawn) = (0.0, 0.0, 0.0, 0.0);
    let mut analytic: Vec<DVec2> = Vec::new();
    let n = 2000;
    for branch in [0.0, std::f64::consts::PI] {
        for i in 0..n {
            let u = std::f64::consts::TAU * i as f64 / n as f64;
            let a = u.cos() * v.x + u.sin() * v.y;
            let w = (-a).atan2(v.z) + branch;
            let normal = DVec3::new(w.cos() * u.cos(), w.cos() * u.sin(), w.sin());
            let p = DVec3::new(u.cos(), u.sin(), 0.0) * big + normal * small;
            let xy = projector.project(p).0;
            analytic.push(xy);
            // Visible when a ray to the eye (started 0.5 mm out) meets nothing.
            let origin = (p + v * 0.5).as_vec3();
            let seen = !bvh.occluded(origin, v.as_vec3(), 0.0, 500.0, |_| false);
            if !seen {
                continue;
            }
            let step = std::f64::consts::TAU / n as f64 * (big + small * w.cos()) * projector.scale;
            let drawn = distance_to_lines(xy, &lines) < 0.5;
            if w.cos() < 0.0 {
                inner_total += step;
                inner_drawn += if drawn { step } else { 0.0 };
            } else {
                outer_total += step;
                outer_drawn += if drawn { step } else { 0.0 };
            }
        }
    }
    let analytic_line = vec![analytic.clone()];
    for p in lines.iter().flatten() {
        let d = analytic.iter().map(|q| q.distance(*p)).fold(f64::INFINITY, f64::min);
        assert!(d < 0.5, "{p} is {d} mm from the analytic contour");
    }
    drop(analytic_line);
    assert!(inner_total > 50.0, "the view shows inner arcs ({inner_total} mm)");
    assert!(inner_drawn / inner_total > 0.9, "inner arcs drawn {inner_drawn} of {inner_total} mm");
    assert!(outer_drawn / outer_total > 0.9, "outer contour drawn {outer_drawn} of {outer_total} mm");
}

/// The lines `options` draw on a radius-10 sphere seen from the front (up +Y, 5 plate mm per
/// model unit), with its outer silhouette engraved as in a run; and that silhouette.
fn sphere_from_the_front(options: &LinesOptions) -> (DrawnLines, Vec<Vec<DVec2>>) {
    let mesh = icosphere(4, 10.0);
    let frame = ModelFrame::with_up(DVec3::ZERO, 40.0, DVec3::Y);
    let projector = Projector::new(Camera::new(&frame, front()), Projection::Orthographic, 5.0).unwrap();
    let hidden = HiddenOptions::default();
    let triangles_2d = project_triangles(&mesh, &projector);
    let depth = DepthBuffer::build(&triangles_2d, &hidden).unwrap();
    let sil = silhouette(&triangles_2d, 0.01).unwrap();
    let input = LineInputs {
        triangles: &mesh,
        projector: &projector,
        depth: &depth,
        hidden: &hidden,
        up: DVec3::Y,
        silhouette: &sil.pieces,
        wireframe: &[],
    };
    (draw(&input, options).unwrap(), sil.pieces)
}

/// The depth style on a sphere seen from the front, with the outer silhouette engraved as in a
/// run: concentric rings, each closed, round to within the facets' sag, none shorter than the
/// crumb limit, and the rings over 60 mm long smooth (the raw level set turns by 10–20° at each
/// facet edge it crosses; after corner cutting no turn is over 8°). The level at the sphere's
/// equator (depth 0 with this spacing) lies on the silhouette, where the hidden-line test
/// flickers edge-on and left it in eight open arcs: it gives way to the silhouette line, as does
/// the ring 0.4 mm inside it; the next ring (1.5 mm in) is kept whole.
#[test]
fn a_spheres_depth_lines_are_smooth_closed_rings() {
    let options = LinesOptions { style: Style::Depth, spacing_mm: 6.0, ..LinesOptions::default() };
    let (drawn, _) = sphere_from_the_front(&options);
    // Depth levels 6 mm apart from −48 to 48 on the front half: ring radii 49.96 (on the
    // silhouette), 49.64, 48.5, 46.6, 43.9, 40.0, 34.6, 27.0 and 13.9 mm.
    assert_eq!(drawn.style.len(), 7, "{} rings", drawn.style.len());
    for ring in &drawn.style {
        assert!(shape::is_closed(ring), "closed");
        assert!(polyline_length(ring) >= 2.0 * options.spacing_mm);
        let max_turn = ring
            .windows(3)
            .filter_map(|w| Some((w[1] - w[0]).try_normalize()?.angle_to((w[2] - w[1]).try_normalize()?).abs()))
            .fold(0.0, f64::max)
            .to_degrees();
        if polyline_length(ring) > 60.0 {
            assert!(max_turn < 8.0, "a kink of {max_turn}°");
        }
        let radii: Vec<f64> = ring.iter().map(|p| p.length()).collect();
        let (lo, hi) = radii.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
        assert!(hi - lo < 0.05 * hi + 0.5, "not round: radius {lo}..{hi}");
    }
}

/// The slices on a sphere seen from the front, with the silhouette engraved as in a run: each
/// tilted section goes round the back where it meets the silhouette, running along it, so its
/// last millimetre gives way to the silhouette line. Every open end is then carried onto the
/// silhouette (within the plate-quality's join distance of it) or, near the top where the
/// sections crowd, onto the next one, bending by well under a right angle; every open slice is
/// one piece with the silhouette (only whole rings near the top, wholly in view, float apart).
#[test]
fn a_spheres_slices_meet_its_silhouette_and_make_one_piece_with_it() {
    let options = LinesOptions::default();
    assert_eq!(options.style, Style::Slices);
    let (drawn, sil) = sphere_from_the_front(&options);
    let closed_sil: Vec<Vec<DVec2>> = sil
        .iter()
        .map(|c| {
            let mut l = c.clone();
            l.push(c[0]);
            l
        })
        .collect();
    let open: Vec<usize> = (0..drawn.style.len()).filter(|&k| !shape::is_closed(&drawn.style[k])).collect();
    assert!(open.len() >= 20, "{} open slices", open.len());
    let mut on_silhouette = 0;
    for &k in &open {
        let line = &drawn.style[k];
        let others: Vec<Vec<DVec2>> =
            drawn.style.iter().enumerate().filter(|(j, _)| *j != k).map(|(_, l)| l.clone()).collect();
        let n = line.len();
        for (end, inner, before) in [(line[0], line[1], line[2]), (line[n - 1], line[n - 2], line[n - 3])] {
            let d = distance_to_lines(end, &closed_sil);
            let to_others = distance_to_lines(end, &others);
            assert!(
                d.min(to_others) <= JOIN_TOUCH_MM,
                "an end {d:.3} mm from the silhouette, {to_others:.3} from the next slice at {end}"
            );
            on_silhouette += usize::from(d <= JOIN_TOUCH_MM);
            let turn = (inner - before).angle_to(end - inner).abs().to_degrees();
            assert!(turn < 60.0, "the end bends by {turn:.0}° at {end}");
        }
    }
    assert!(on_silhouette as f64 >= 0.9 * 2.0 * open.len() as f64, "{on_silhouette} of {} ends", 2 * open.len());
    let mut all: Vec<&[DVec2]> = drawn.style.iter().chain(&drawn.accents).map(Vec::as_slice).collect();
    all.extend(closed_sil.iter().map(Vec::as_slice));
    let groups = shape::touching_groups(&all, JOIN_TOUCH_MM);
    let silhouette_group = groups[all.len() - 1];
    for &k in &open {
        assert_eq!(groups[k], silhouette_group, "slice {k} is a piece apart: {groups:?}");
    }
    // What floats apart are whole rings seen from above: near the top the tilted sections are
    // wholly in view (the crown's ring of a head).
    for (k, line) in drawn.style.iter().enumerate() {
        assert!(groups[k] == silhouette_group || shape::is_closed(line), "chain {k} is a piece apart");
    }
}

/// On a wireframe (grid or field) the contour pieces that touch nothing are kept, however short:
/// they are what is drawn where the quads leave a hole. The torus's inner arcs seen from 30°
/// above float free of everything here (no silhouette, no wireframe); with every piece under the
/// speck length they would all go as specks in a line style, and they all stay for the field.
#[test]
fn a_wireframe_style_keeps_the_contour_pieces_that_touch_nothing() {
    let mesh = torus(160, 64, 20.0, 6.0);
    let view = ViewAngles { az: 0.0, el: 30.0, roll: 0.0 };
    let all_specks = |style| LinesOptions { style, min_piece_mm: 1.0e4, ..LinesOptions::default() };
    let (grid, _) = contours_with(&mesh, DVec3::Z, view, 2.0, &all_specks(Style::Grid));
    let (field, _) = contours_with(&mesh, DVec3::Z, view, 2.0, &all_specks(Style::Field));
    assert!(grid.len() >= 2, "{} contour pieces", grid.len());
    assert_eq!(field, grid);
    let (depth, _) = contours_with(&mesh, DVec3::Z, view, 2.0, &all_specks(Style::Depth));
    assert!(depth.is_empty(), "a line style drops them: {} left", depth.len());
}

/// The crumb limit of the accents holds against a chain's visible length as the mesh gives it,
/// not after the corner cutting, which shortens a coarse loop (here 61.3 mm to 60.9; a 3.2 mm fold
/// on the Buddha's robe was smoothed to 2.98 mm and dropped, though the recall's ray-cast
/// contour counts it). A coarse sphere (icosphere of 80 faces, radius 10 at 1 plate mm per
/// unit) seen from the front, with the limit set between the loop's smoothed and raw lengths:
/// the loop is still drawn, and every point of the analytic silhouette circle has a drawn line
/// within 1 mm running within 30° of the circle (the recall's test).
#[test]
fn a_loop_the_smoothing_shortens_below_the_crumb_limit_is_still_drawn() {
    let mesh = icosphere(1, 10.0);
    let frame = ModelFrame::with_up(DVec3::ZERO, 40.0, DVec3::Y);
    let projector = Projector::new(Camera::new(&frame, front()), Projection::Orthographic, 1.0).unwrap();
    let raw: Vec<Vec<DVec2>> = contours::occluding_contours(&mesh, &projector, 0)
        .iter()
        .map(|l| l.iter().map(|p| projector.project(*p).0).collect())
        .collect();
    assert_eq!(raw.len(), 1, "one contour loop");
    let raw_mm = polyline_length(&raw[0]);
    let smoothed_mm = polyline_length(&shape::smooth(&raw[0], LinesOptions::default().smooth_rounds));
    assert!(smoothed_mm < raw_mm - 0.2, "the smoothing shortens the loop: {raw_mm} -> {smoothed_mm} mm");
    let limit = (raw_mm + smoothed_mm) / 2.0;
    let options = LinesOptions { style: Style::Grid, min_chain_mm: limit, ..LinesOptions::default() };
    let (lines, _) = contours_with(&mesh, DVec3::Y, front(), 1.0, &options);
    assert!(!lines.is_empty(), "the {raw_mm:.2} mm loop (smoothed {smoothed_mm:.2}) went as a crumb under {limit:.2}");
    let index = SegmentIndex::of_polylines(lines.iter().map(|l| l.as_slice()), 1.0);
    for i in 0..360 {
        let a = (i as f64).to_radians();
        let (p, tangent) = (DVec2::new(a.cos(), a.sin()) * 10.0, DVec2::new(-a.sin(), a.cos()));
        assert!(index.near(p, Some(tangent), 1.0, 30.0), "the silhouette circle is not drawn at {p}");
    }
}

/// The report's accent lengths are those of the accents as drawn: with the ends carried across
/// other lines and without the specks (the torus of the test above, its contour pieces all
/// specks to a line style; main reported their length before both). With creases on too, the
/// two lengths add up to the engraved accents.
#[test]
fn the_accent_lengths_are_those_engraved() {
    let mesh = torus(160, 64, 20.0, 6.0);
    let view = ViewAngles { az: 0.0, el: 30.0, roll: 0.0 };
    let sum = |d: &DrawnLines| d.accents.iter().map(|l| polyline_length(l)).sum::<f64>();
    let grid = drawn_with(&mesh, DVec3::Z, view, 2.0, &LinesOptions { style: Style::Grid, ..LinesOptions::default() });
    assert!(grid.contour_engraved_mm > 10.0, "{}", grid.contour_engraved_mm);
    assert!(
        (grid.contour_engraved_mm - sum(&grid)).abs() < 1e-9,
        "{} against {}",
        grid.contour_engraved_mm,
        sum(&grid)
    );
    let specks = LinesOptions { style: Style::Depth, min_piece_mm: 1.0e4, ..LinesOptions::default() };
    let depth = drawn_with(&mesh, DVec3::Z, view, 2.0, &specks);
    assert!(depth.accents.is_empty());
    assert_eq!(depth.contour_engraved_mm, 0.0);
    let lines = LineSet { contours: true, creases: true, suggestive: false };
    let both = drawn_with(
        &mesh,
        DVec3::Z,
        view,
        2.0,
        &LinesOptions { style: Style::Grid, lines, crease_deg: 5.0, ..LinesOptions::default() },
    );
    assert!(both.crease_mm > 0.0, "the torus's facets give creases beyond 5°");
    assert!((both.contour_engraved_mm + both.crease_mm - sum(&both)).abs() < 1e-9);
}

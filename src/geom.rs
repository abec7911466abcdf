//! Small planar-polygon helpers on `glam` f64 vectors used by every stage: Newell area vectors,
//! centroids, and a plane frame. Heavier 2D work (booleans, containment, triangulation) belongs
//! to dedicated crates in later stages; these few formulas are kept here because they are the
//! definitions the features are specified by.

use glam::{DVec2, DVec3};

/// Twice-area vector of a closed ring (Newell's method, relative to the first point for
/// precision). Its direction is the ring's normal by the right-hand rule, its length twice the area.
pub fn ring_area_vector2(points: &[DVec3]) -> DVec3 {
    let Some(&p0) = points.first() else { return DVec3::ZERO };
    let mut n = DVec3::ZERO;
    for i in 1..points.len().saturating_sub(1) {
        n += (points[i] - p0).cross(points[i + 1] - p0);
    }
    n
}

/// Unit normal, area (outer minus holes) and area-weighted centroid of a polygon with holes.
/// Returns `None` when the outer ring has no area.
pub fn polygon_props(rings: &[Vec<DVec3>]) -> Option<(DVec3, f64, DVec3)> {
    let outer = rings.first()?;
    let n2 = ring_area_vector2(outer);
    let len = n2.length();
    if len <= 0.0 || !len.is_finite() {
        return None;
    }
    let normal = n2 / len;
    let mut area = 0.0;
    let mut moment = DVec3::ZERO;
    for (k, ring) in rings.iter().enumerate() {
        let (a, c) = ring_area_centroid(ring, normal);
        let sign = if k == 0 { 1.0 } else { -1.0 };
        area += sign * a;
        moment += sign * a * c;
    }
    let centroid = if area.abs() > 0.0 { moment / area } else { mean(outer) };
    Some((normal, area.max(0.0), centroid))
}

/// Unsigned area and centroid of one ring projected on the plane with normal `n`.
fn ring_area_centroid(ring: &[DVec3], n: DVec3) -> (f64, DVec3) {
    let Some(&p0) = ring.first() else { return (0.0, DVec3::ZERO) };
    let mut area = 0.0;
    let mut moment = DVec3::ZERO;
    for i in 1..ring.len().saturating_sub(1) {
        let a = (ring[i] - p0).cross(ring[i + 1] - p0).dot(n) * 0.5;
        area += a;
        moment += a * (p0 + ring[i] + ring[i + 1]) / 3.0;
    }
    if area.abs() > 1e-300 { (area.abs(), moment / area) } else { (0.0, mean(ring)) }
}

pub fn mean(points: &[DVec3]) -> DVec3 {
    if points.is_empty() {
        return DVec3::ZERO;
    }
    points.iter().copied().sum::<DVec3>() / points.len() as f64
}

/// An orthonormal frame on a plane: `u` horizontal (along the plane's intersection with the
/// ground), `v = n × u` (up the plane for walls and slopes). For horizontal planes `u` follows
/// `hint` (a direction in the plane, e.g. the longest edge) or world X.
pub fn plane_frame(n: DVec3, hint: Option<DVec3>) -> (DVec3, DVec3) {
    let horizontal = DVec3::Z.cross(n);
    let u = if horizontal.length() > 1e-6 {
        // u = Z × n gives v = n × u = Z − n·n_z: right-handed (u × v = n) with v upwards.
        horizontal.normalize()
    } else {
        let h = hint.map(|h| h - n * h.dot(n)).filter(|h| h.length() > 1e-9).unwrap_or(DVec3::X);
        (h - n * h.dot(n)).normalize()
    };
    let v = n.cross(u).normalize();
    (u, v)
}

/// Coordinates of `p` in the frame (`origin`, `u`, `v`).
pub fn to_2d(p: DVec3, origin: DVec3, u: DVec3, v: DVec3) -> DVec2 {
    let d = p - origin;
    DVec2::new(d.dot(u), d.dot(v))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(z: f64, s: f64) -> Vec<DVec3> {
        vec![DVec3::new(0.0, 0.0, z), DVec3::new(s, 0.0, z), DVec3::new(s, s, z), DVec3::new(0.0, s, z)]
    }

    #[test]
    fn area_normal_centroid_with_hole() {
        let outer = square(1.0, 4.0);
        let hole: Vec<DVec3> = square(1.0, 1.0).iter().rev().map(|p| *p + DVec3::new(2.0, 2.0, 0.0)).collect();
        let (n, a, c) = polygon_props(&[outer, hole]).unwrap();
        assert!((n - DVec3::Z).length() < 1e-12);
        assert!((a - 15.0).abs() < 1e-12);
        // Moment of 16 at (2,2) minus 1 at (2.5,2.5), over 15.
        let expect = (16.0 * 2.0 - 2.5) / 15.0;
        assert!((c.x - expect).abs() < 1e-12 && (c.y - expect).abs() < 1e-12 && (c.z - 1.0).abs() < 1e-12);
    }

    #[test]
    fn frame_of_a_wall_points_up() {
        let (u, v) = plane_frame(DVec3::new(0.0, -1.0, 0.0), None);
        assert!((v - DVec3::Z).length() < 1e-12, "{v}");
        assert!((u.cross(v) - DVec3::new(0.0, -1.0, 0.0)).length() < 1e-12);
        let (u, _) = plane_frame(DVec3::Z, Some(DVec3::new(0.0, 3.0, 0.0)));
        assert!((u - DVec3::Y).length() < 1e-12);
    }

    #[test]
    fn degenerate_ring_has_no_props() {
        let line = vec![DVec3::ZERO, DVec3::X, DVec3::X * 2.0];
        assert!(polygon_props(&[line]).is_none());
    }
}

/// Triangles of a planar polygon with holes (earcut, through `geo`), as index triples into the
/// rings' vertices concatenated (outer ring first, then the holes in order).
pub fn triangulate(rings: &[Vec<DVec3>], normal: DVec3) -> Vec<[usize; 3]> {
    use geo::TriangulateEarcut;
    let Some(outer) = rings.first() else { return Vec::new() };
    if outer.len() == 3 && rings.len() == 1 {
        return vec![[0, 1, 2]];
    }
    let (u, v) = plane_frame(normal, None);
    let origin = outer[0];
    let ring2 = |r: &Vec<DVec3>| {
        geo::LineString::from(
            r.iter()
                .map(|p| {
                    let q = to_2d(*p, origin, u, v);
                    geo::Coord { x: q.x, y: q.y }
                })
                .collect::<Vec<_>>(),
        )
    };
    let poly = geo::Polygon::new(ring2(outer), rings[1..].iter().map(ring2).collect());
    let t = poly.earcut_triangulation();
    t.triangle_indices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

#[cfg(test)]
mod triangulate_tests {
    use super::*;

    #[test]
    fn an_l_shape_with_a_hole_is_covered_exactly() {
        let p = |x: f64, y: f64| DVec3::new(x, y, 2.0);
        let outer = vec![p(0.0, 0.0), p(4.0, 0.0), p(4.0, 2.0), p(2.0, 2.0), p(2.0, 4.0), p(0.0, 4.0)];
        let hole = vec![p(0.5, 0.5), p(0.5, 1.0), p(1.0, 1.0), p(1.0, 0.5)];
        let rings = vec![outer, hole];
        let all: Vec<DVec3> = rings.iter().flatten().copied().collect();
        let tris = triangulate(&rings, DVec3::Z);
        let area: f64 = tris.iter().map(|t| (all[t[1]] - all[t[0]]).cross(all[t[2]] - all[t[0]]).length() / 2.0).sum();
        assert!((area - (12.0 - 0.25)).abs() < 1e-9, "{area}");
    }
}

/// Six decimals: outputs stay byte-stable across float noise and readable (−0 becomes 0).
pub fn round6(x: f64) -> f64 {
    let r = (x * 1e6).round() / 1e6;
    if r == 0.0 { 0.0 } else { r }
}

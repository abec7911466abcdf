//! InsetAttach (appendix C): serves `window` and `opening` faces. Constraints: the component's
//! outline lies strictly inside the slot polygon (containment, tested with `geo`), clear of the
//! linear members on the slot's boundary by their half width; its boxes collide with nothing
//! placed before it but its host face. Candidates are tried at shrinking scales and at the
//! polygon's centroid; the wall left around the component is the slot with its hole cut out.
//! Open shutters are added only where they lie on the wall's plane, clear of its members.

use std::collections::{BTreeMap, BTreeSet};

use geo::{Contains, Coord, LineString, Polygon};
use glam::{DVec2, DVec3, Vec3};

use super::Component;
use super::placement::{Candidate, Ctx, Failure, colour, commit, frame, key, ring_mesh, to_geo, v3};
use super::world::World;
use crate::attrs::SlotAttributes;
use crate::library::mesh;
use crate::library::{Asset, Geometry};
use crate::params::ParamValue;

/// InsetAttach: fit the component's outline strictly inside the slot polygon (clear of the
/// linear members on its boundary), recess it, cut its hole (the rest of the slot stays wall).
pub(super) fn inset_attach(
    ctx: &mut Ctx,
    world: &World,
    s: &SlotAttributes,
    asset: &Asset,
    theta: &BTreeMap<String, ParamValue>,
    fallback: bool,
) -> Result<Component, Failure> {
    let f = &ctx.g.faces[s.id];
    let is_door = s.role == "opening";
    let head = match theta.get("head_profile") {
        Some(ParamValue::Text(h)) => h.clone(),
        _ => "flat".into(),
    };
    // Clearance from the members on the boundary (a beam along the sill, a pillar at the jamb).
    let mut clear = 0.01f64;
    for &e in &ctx.shell.faces[s.id].edges {
        if let Some(h) = ctx.member_half.get(&(e as usize)) {
            clear = clear.max(f64::from(*h) + 0.01);
        }
    }
    // A slot polygon without area (a sliver a real shell has) holds nothing.
    let Some(poly) = super::placement::solid_polygon(&f.polygon) else {
        return Err(Failure::DoesNotFit("the slot polygon has no area".into()));
    };
    let (cx, cy) = (f.width_u / 2.0, f.height_v / 2.0);
    let (w0, h0) = if ctx.cx.opts.constraints {
        (f.width_u - 2.0 * clear, f.height_v - 2.0 * clear)
    } else {
        (f.width_u, f.height_v)
    };
    if w0 < 0.15 || h0 < 0.15 {
        return Err(Failure::DoesNotFit(format!(
            "the slot ({:.2} × {:.2} m) leaves no room inside its {:.2} m clearance",
            f.width_u, f.height_v, clear
        )));
    }
    let scales: &[f64] = if !ctx.cx.opts.constraints {
        &[1.0]
    } else if fallback {
        &[1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.33, 0.25]
    } else {
        &[1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.33]
    };
    // Centres to try: the bounding box's, then the polygon's centroid (a triangular slot).
    let mut centres = vec![(cx, cy)];
    if ctx.cx.opts.constraints
        && let Some(c) = geo::Centroid::centroid(&poly)
        && (c.x() - cx).abs() + (c.y() - cy).abs() > 1e-3
    {
        centres.push((c.x(), c.y()));
    }
    let wall = ctx.wall_material.clone();
    let mut last = Failure::DoesNotFit(format!("no {} outline fits inside the slot polygon", head));
    for (k, &(cx, cy)) in scales.iter().flat_map(|k| centres.iter().map(move |c| (*k, c))) {
        let (w, h) = (w0 * k, h0 * k);
        let y0 = cy - h / 2.0;
        let out2: Vec<DVec2> = mesh::outline(w as f32, h as f32, 0.0, &head)
            .iter()
            .map(|p| DVec2::new(cx + p.x as f64, y0 + p.y as f64))
            .collect();
        if ctx.cx.opts.constraints && !poly.contains(&Polygon::new(to_geo(&out2), vec![])) {
            continue;
        }
        let local = match &asset.geometry {
            Geometry::Mesh(m) => mesh::fitted(m, Vec3::new(w as f32, h as f32, asset.size[2] as f32), true),
            _ => mesh::opening(asset, theta, w as f32, h as f32, &wall, is_door, ctx.cx.opts.detail),
        };
        let rot = frame(f.u, f.v, f.normal);
        let t = v3(f.origin + f.u * cx + f.v * y0);
        let k = key(asset, theta, &[w as f32, h as f32]) + &wall + if is_door { "|door" } else { "" };
        // Shutters, when θ asks for them and the wall beside the window has room: on this wall's
        // plane, clear of its linear members; dropped (θ says so) when they would collide.
        let outline32 = mesh::outline(w as f32, h as f32, 0.0, &head);
        let hj = mesh::jamb_height(&outline32, w as f32);
        let want = !is_door
            && matches!(theta.get("shutters"), Some(ParamValue::Bool(true)))
            && matches!(asset.geometry, Geometry::Procedural { .. });
        let tries: &[bool] = match (want, ctx.cx.opts.constraints) {
            (false, _) => &[false],
            (true, false) => &[true],
            (true, true) if shutters_fit(ctx, s.id, cx, y0, w, f64::from(hj)) => &[true, false],
            (true, true) => &[false],
        };
        // A high level's trim on the wall round the opening (lintel or voussoirs, the sill's
        // nose): tried first, left off where it would collide.
        // The shell's members (beams, braces) come first: a trim that would cross one is left off.
        let trim = (ctx.cx.opts.detail == mesh::Detail::High && matches!(asset.geometry, Geometry::Procedural { .. }))
            .then(|| mesh::trim(asset, theta, w as f32, h as f32, is_door))
            .filter(|m| !ctx.cx.opts.constraints || clear_of_members(ctx, s.id, &footprints(m, cx, y0)));
        let trims: &[bool] = if trim.is_some() { &[true, false] } else { &[false] };
        let mut placed = None;
        for (with_trim, &with) in trims.iter().flat_map(|&a| tries.iter().map(move |b| (a, b))) {
            let mut parts = vec![(Some(k.clone()), local.clone(), t)];
            if let Some(m) = trim.as_ref().filter(|_| with_trim) {
                parts.push((Some(key(asset, theta, &[w as f32, h as f32]) + "|trim"), m.clone(), t));
            }
            if with {
                let mut m = mesh::shutters(asset, w as f32, hj, ctx.cx.opts.detail);
                m.tint(colour(theta, "shutter_colour"), |_| false);
                parts.push((Some(key(asset, theta, &[w as f32, hj]) + "|shutters"), m, t));
            }
            match commit(ctx, world, s, theta, Candidate { parts, rot, hosts: BTreeSet::from([s.id]) }) {
                Ok(mut c) => {
                    if want && !with {
                        std::sync::Arc::make_mut(&mut c.theta).insert("shutters".into(), ParamValue::Bool(false));
                    }
                    placed = Some(c);
                    break;
                }
                Err(e) => last = e,
            }
        }
        if let Some(mut c) = placed {
            // The wall left around the component: the slot polygon with the footprint cut out.
            let mut rings: Vec<Vec<DVec3>> =
                f.polygon.iter().map(|r| r.iter().map(|p| f.origin + f.u * p.x + f.v * p.y).collect()).collect();
            rings.push(out2.iter().rev().map(|p| f.origin + f.u * p.x + f.v * p.y).collect());
            c.surround = Some(ctx.store(None, ring_mesh(&rings, f.normal, &wall)));
            return Ok(c);
        }
    }
    Err(last)
}

/// Whether open shutters beside a window (`w` wide, jambs `hj` high, bottom centre at `cx`,
/// `y0` in the slot's frame) lie on the wall: inside the slot polygon joined with the coplanar
/// faces around it, and clear of every active linear member on that plane.
fn shutters_fit(ctx: &Ctx, slot: usize, cx: f64, y0: f64, w: f64, hj: f64) -> bool {
    use geo::BooleanOps;
    let f = &ctx.g.faces[slot];
    let to2 = |p: DVec3| crate::geom::to_2d(p, f.origin, f.u, f.v);
    let on_plane = |p: DVec3| (p - f.origin).dot(f.normal).abs() < 0.01;
    if hj <= 1e-6 || w <= 1e-6 {
        return false;
    }
    let Some(slot_poly) = super::placement::solid_polygon(&f.polygon) else { return false };
    let mut wall = geo::MultiPolygon::new(vec![slot_poly]);
    let mut near: BTreeSet<usize> = BTreeSet::new();
    for &e in &ctx.shell.faces[slot].edges {
        near.extend(ctx.shell.edges[e as usize].faces.iter().map(|&x| x as usize));
    }
    for &n in near.iter().filter(|&&n| n != slot) {
        let g = &ctx.g.faces[n];
        if g.normal.dot(f.normal) < 0.999 || !on_plane(g.centre) {
            continue;
        }
        let rings: Vec<Vec<DVec2>> = ctx.shell.faces[n]
            .rings
            .iter()
            .map(|r| r.iter().map(|&v| to2(ctx.shell.vertices[v as usize])).collect())
            .collect();
        let Some(p) = super::placement::solid_polygon(&rings) else { continue };
        wall = wall.union(&p);
    }
    let rect = |x0: f64, x1: f64| {
        Polygon::new(LineString::from(vec![(x0, y0), (x1, y0), (x1, y0 + hj), (x0, y0 + hj)]), vec![])
    };
    let spans = mesh::shutter_spans(w as f32).map(|(a, b)| [cx + f64::from(a), y0, cx + f64::from(b), y0 + hj]);
    spans.iter().all(|&[x0, _, x1, _]| wall.contains(&rect(x0, x1))) && clear_of_members(ctx, slot, &spans)
}

/// The rectangles (`[x0, y0, x1, y1]` in the slot's frame) a component's part boxes cover on the
/// wall, its frame's origin at (`cx`, `y0`).
fn footprints(m: &mesh::Mesh, cx: f64, y0: f64) -> Vec<[f64; 4]> {
    m.boxes
        .iter()
        .map(|b| {
            let (lo, hi) = b
                .corners()
                .iter()
                .fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), c| (lo.min(*c), hi.max(*c)));
            [cx + f64::from(lo.x), y0 + f64::from(lo.y), cx + f64::from(hi.x), y0 + f64::from(hi.y)]
        })
        .collect()
}

/// Whether the rectangles (`[x0, y0, x1, y1]` in the slot's frame) keep clear, by each one's half
/// width and 1 cm, of every active linear member on the slot's plane.
pub(super) fn clear_of_members(ctx: &Ctx, slot: usize, rects: &[[f64; 4]]) -> bool {
    use geo::Intersects;
    let f = &ctx.g.faces[slot];
    let to2 = |p: DVec3| crate::geom::to_2d(p, f.origin, f.u, f.v);
    let members: Vec<(geo::Line<f64>, f64)> = ctx
        .plane_members(slot)
        .into_iter()
        .map(|e| {
            let edge = &ctx.shell.edges[e];
            let (p2, q2) = (to2(ctx.shell.vertices[edge.v[0] as usize]), to2(ctx.shell.vertices[edge.v[1] as usize]));
            let half = ctx.member_half.get(&e).map_or(0.06, |h| f64::from(*h));
            (geo::Line::new(Coord { x: p2.x, y: p2.y }, Coord { x: q2.x, y: q2.y }), half + 0.01)
        })
        .collect();
    rects.iter().all(|&[x0, y0, x1, y1]| {
        members.iter().all(|(line, grow)| {
            let r = Polygon::new(
                LineString::from(vec![
                    (x0 - grow, y0 - grow),
                    (x1 + grow, y0 - grow),
                    (x1 + grow, y1 + grow),
                    (x0 - grow, y1 + grow),
                ]),
                vec![],
            );
            !r.intersects(line)
        })
    })
}

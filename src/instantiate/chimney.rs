//! Chimneys: the stacks a building's sloped roofs carry (`sloped_roof.chimneys`, set by the
//! styles that have them and by "a chimney", "chimneys" or "two chimneys" in the style text),
//! placed after every slot under the same hard constraints as a component. The building gets as
//! many stacks as the most any of its sloped roof slots asks for, dealt in turn to its roof planes
//! (coplanar roof faces joined by edges) that ask for some, largest first: a gable's two planes
//! get one each, a quarter in from opposite ends. A stack stands upright near its plane's ridge:
//! its plan footprint lies inside the plane, 0.15 m clear of its edges and of the linear members
//! on it, and its boxes collide with nothing but the roof it rises through. Positions are tried
//! from the preferred one outwards and down the slope; a stack that fits nowhere is not placed,
//! and a `chimney-not-placed` diagnostic on the plane's largest face says why. Each is a component
//! of its own (`face_012_chimney_1`, role `chimney`), placed afresh by every build after the
//! slots, so an incremental build places it as a fresh one does.

use std::collections::{BTreeMap, BTreeSet};

use geo::{BooleanOps, BoundingRect, Contains, LineString, MultiPolygon, Polygon};
use glam::{DVec2, DVec3, Quat, Vec3};

use super::placement::{Ctx, describe_hits};
use super::world::World;
use super::{Building, Component, Diagnostic, Instance};
use crate::library::Library;
use crate::library::mesh::{Detail, Mesh};
use crate::num::Clamp;
use crate::params::ParamValue;
use crate::recipe::SlotKind;

/// The stack's plan size: across the slope (along the ridge) and down it (m).
const WIDTH_M: f64 = 0.7;
const DEPTH_M: f64 = 0.55;
/// Clearance of the footprint from the plane's edges, in the plane (m).
const MARGIN_M: f64 = 0.15;
/// The stack's top stands this far above the roof where it leaves it, and at least this far
/// above the ridge when it is within 3 m of it (the usual building rules).
const ABOVE_ROOF_M: f64 = 1.0;
const ABOVE_RIDGE_M: f64 = 0.6;
/// The oversailing cap: how far it stands proud of the stack and how tall it is (m).
const CAP_PROUD_M: f32 = 0.06;
const CAP_M: f32 = 0.15;

/// The chimney count `theta` asks for (0 when it says none).
fn count(theta: &BTreeMap<String, ParamValue>) -> usize {
    match theta.get("chimneys") {
        Some(ParamValue::Int(n)) => (*n).clamped(0, 8) as usize,
        _ => 0,
    }
}

/// The preferred place of stack `k` of `n` across the plane, as a share of its width: one stack
/// stands a quarter in (on a gable's two planes, at opposite ends, each plane's `u` running the
/// other way); several are spread evenly.
fn preferred(k: usize, n: usize) -> f64 {
    if n == 1 { 0.25 } else { (k as f64 + 0.5) / n as f64 }
}

/// The stack's material: the walls' where the library says they are masonry (brick, stone,
/// concrete: a concrete block gets a concrete stack), else red brick (a rendered, timber or clad
/// house has a brick stack).
fn stack_material(wall: &str, lib: &Library) -> String {
    let base = wall.split('~').next().unwrap_or(wall);
    if lib.materials.get(base).is_some_and(|m| m.masonry) { wall.to_string() } else { "brick_red".to_string() }
}

/// One stack in the building frame: `c` the centre of its plan footprint, `along` and `down` the
/// horizontal axes across and down the slope, from `z0` (its foot, under the roof) to `z1`.
fn stack_mesh(material: &str, c: DVec3, [along, down]: [DVec3; 2], [z0, z1]: [f64; 2], detail: Detail) -> Mesh {
    let mut m = Mesh::default();
    let rot = Quat::from_mat3(&glam::Mat3::from_cols(along.as_vec3(), down.as_vec3(), Vec3::Z)).normalize();
    let (w, d) = (WIDTH_M as f32 / 2.0, DEPTH_M as f32 / 2.0);
    let at = |z: f64| Vec3::new(c.x as f32, c.y as f32, z as f32);
    let body_top = z1 - f64::from(CAP_M);
    m.cuboid(material, at((z0 + body_top) / 2.0), Vec3::new(w, d, ((body_top - z0) / 2.0) as f32), rot);
    if detail == Detail::High {
        // An oversailing course under the cap.
        let z = body_top - 0.16;
        m.cuboid(material, at(z), Vec3::new(w + CAP_PROUD_M / 2.0, d + CAP_PROUD_M / 2.0, 0.035), rot);
    }
    let cap = if detail == Detail::High { "stone_ashlar" } else { material };
    m.cuboid(cap, at(z1 - f64::from(CAP_M) / 2.0), Vec3::new(w + CAP_PROUD_M, d + CAP_PROUD_M, CAP_M / 2.0), rot);
    if detail != Detail::Low {
        // Two pots on the cap, one per flue.
        let (sides, r, h) = if detail == Detail::High { (14, 0.09f32, 0.4f32) } else { (8, 0.09, 0.35) };
        for s in [-0.5f32, 0.5] {
            let p = at(z1) + rot * Vec3::new(s * w, 0.0, 0.0);
            m.cylinder("tile_terracotta", p, p + Vec3::Z * h, r, sides);
            if detail == Detail::High {
                m.cylinder("tile_terracotta", p + Vec3::Z * (h - 0.05), p + Vec3::Z * h, r + 0.02, sides);
            }
        }
    }
    m
}

/// One roof plane: the built sloped roof faces that are coplanar and joined by edges, in the
/// frame of the largest of them (`main`).
struct Plane {
    faces: BTreeSet<usize>,
    main: usize,
    area: f64,
    /// The faces' union in `main`'s slot frame (the plane's roof windows are holes in it).
    shape: MultiPolygon<f64>,
    /// Its bounding box in that frame: x across the slope, y up it.
    lo: DVec2,
    hi: DVec2,
    /// The highest point of the plane (its ridge).
    ridge: f64,
    /// The most stacks any of its faces asks for.
    wants: usize,
}

/// The roof planes of `b`'s built sloped roofs that ask for stacks: faces joined where they share
/// an edge and are coplanar (within 2.5° and 2 cm).
fn planes(ctx: &Ctx, b: &Building) -> Vec<Plane> {
    let roofs: BTreeMap<usize, usize> = b
        .components
        .iter()
        .filter(|c| c.kind == SlotKind::Face && c.role == "sloped_roof" && c.boxes.is_empty())
        .map(|c| (c.slot, count(&c.theta)))
        .collect();
    let ids: Vec<usize> = roofs.keys().copied().collect();
    let index: BTreeMap<usize, usize> = ids.iter().enumerate().map(|(i, f)| (*f, i)).collect();
    let mut parent: Vec<usize> = (0..ids.len()).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let g = ctx.g;
    for &f in &ids {
        for &e in &ctx.shell.faces[f].edges {
            for &h in &ctx.shell.edges[e as usize].faces {
                let h = h as usize;
                let (Some(&i), Some(&j)) = (index.get(&f), index.get(&h)) else { continue };
                let (a, c) = (&g.faces[f], &g.faces[h]);
                if h != f && a.normal.dot(c.normal) > 0.999 && (c.centre - a.centre).dot(a.normal).abs() < 0.02 {
                    let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
                    parent[ri.max(rj)] = ri.min(rj);
                }
            }
        }
    }
    let mut groups: BTreeMap<usize, BTreeSet<usize>> = BTreeMap::new();
    for (i, &f) in ids.iter().enumerate() {
        let r = root(&mut parent, i);
        groups.entry(r).or_default().insert(f);
    }
    let mut out = Vec::new();
    // Only the planes that ask for a stack are drawn in the plane (most styles ask for none, and
    // every build comes here).
    for faces in groups.into_values().filter(|faces| faces.iter().any(|f| roofs[f] > 0)) {
        let Some(main) =
            faces.iter().copied().max_by(|a, c| g.faces[*a].area.total_cmp(&g.faces[*c].area).then(c.cmp(a)))
        else {
            continue;
        };
        let m = &g.faces[main];
        let to2 = |v: u32| {
            let p = crate::geom::to_2d(ctx.shell.vertices[v as usize], m.origin, m.u, m.v);
            geo::Coord { x: p.x, y: p.y }
        };
        let mut shape = MultiPolygon::new(vec![]);
        let mut ridge = f64::NEG_INFINITY;
        for &f in &faces {
            let rings: Vec<LineString<f64>> = ctx.shell.faces[f]
                .rings
                .iter()
                .map(|r| LineString::from(r.iter().map(|&v| to2(v)).collect::<Vec<_>>()))
                .collect();
            ridge = ctx.shell.faces[f]
                .rings
                .iter()
                .flatten()
                .map(|&v| ctx.shell.vertices[v as usize].z)
                .fold(ridge, f64::max);
            let Some((outer, holes)) = rings.split_first() else { continue };
            shape = shape.union(&Polygon::new(outer.clone(), holes.to_vec()));
        }
        let Some(bb) = shape.bounding_rect() else { continue };
        out.push(Plane {
            area: faces.iter().map(|f| g.faces[*f].area).sum(),
            wants: faces.iter().map(|f| roofs[f]).max().unwrap_or(0),
            faces,
            main,
            shape,
            lo: DVec2::new(bb.min().x, bb.min().y),
            hi: DVec2::new(bb.max().x, bb.max().y),
            ridge,
        });
    }
    out
}

/// Places the chimneys the building's sloped roofs ask for: as many stacks as the most any roof
/// slot's θ says (`sloped_roof.chimneys`), dealt in turn to the roof planes whose faces ask for
/// some, largest first (a gable's two planes get one each, at opposite ends); a stack that fits
/// nowhere on its plane adds a `chimney-not-placed` diagnostic on the plane's largest face.
pub(super) fn add(ctx: &mut Ctx, world: &mut World, b: &mut Building) {
    let mut planes = planes(ctx, b);
    let Some(n) = planes.iter().map(|p| p.wants).max() else { return };
    planes.sort_by(|a, c| c.area.total_cmp(&a.area).then(a.main.cmp(&c.main)));
    let material = stack_material(&ctx.wall_material, ctx.cx.lib);
    let mut on = vec![0usize; planes.len()];
    for i in 0..n {
        on[i % planes.len()] += 1;
    }
    for (p, &m) in planes.iter().zip(&on) {
        for k in 0..m {
            let f = p.main;
            match place(ctx, world, b, p, k, m, &material) {
                Ok(c) => b.components.push(c),
                Err(why) => b.diagnostics.push(Diagnostic {
                    code: "chimney-not-placed",
                    severity: "warning",
                    slot: Some(format!("face {f}")),
                    message: format!("a chimney on the roof plane of face {f} (sloped_roof) was not placed: {why}"),
                }),
            }
        }
    }
}

/// Stack `k` of the `m` on plane `p`, placed (occupying the world), or why it fits nowhere.
#[allow(clippy::too_many_arguments)]
fn place(
    ctx: &mut Ctx,
    world: &mut World,
    b: &Building,
    p: &Plane,
    k: usize,
    m: usize,
    material: &str,
) -> Result<Component, String> {
    let fm = &ctx.g.faces[p.main];
    // Down the slope in plan, and how much of the plane's `v` is plan (cos of the slope).
    let plan = DVec3::new(fm.v.x, fm.v.y, 0.0);
    let cos = plan.length();
    if fm.normal.z < 0.2 || cos < 0.25 {
        return Err(format!(
            "the plane is too steep ({:.0}°) to carry a stack",
            fm.normal.z.clamped(-1.0, 1.0).acos().to_degrees()
        ));
    }
    let down = -plan / cos;
    let along = fm.u.normalize_or_zero();
    // Its footprint in the plane's frame: WIDTH_M along u, DEPTH_M in plan (longer up the plane).
    let (w, d) = (WIDTH_M, DEPTH_M / cos);
    let at = |x: f64, y: f64| fm.origin + fm.u * x + fm.v * y;
    let constraints = ctx.cx.opts.constraints;
    let hosts = p.faces.clone();
    let pref = preferred(k, m);
    let mut shares = vec![pref];
    for step in [0.08, 0.16, 0.25, 0.35] {
        shares.extend([pref - step, pref + step].into_iter().filter(|s| (0.0..=1.0).contains(s)));
    }
    let mut why = format!(
        "no {WIDTH_M:.2} × {DEPTH_M:.2} m stack fits on the plane ({:.2} × {:.2} m) {MARGIN_M:.2} m clear of its edges",
        p.hi.x - p.lo.x,
        p.hi.y - p.lo.y
    );
    for share in shares {
        let x0 = p.lo.x + (p.hi.x - p.lo.x - w) * share;
        // From just under the ridge down the slope, in steps of 0.4 m.
        for step in 0..64 {
            let y1 = p.hi.y - 0.25 - 0.4 * f64::from(step);
            let y0 = y1 - d;
            if y0 < p.lo.y {
                break;
            }
            let (x1, rect) = (x0 + w, [x0, y0, x0 + w, y1]);
            if constraints {
                let g = MARGIN_M;
                let grown = Polygon::new(
                    LineString::from(vec![(x0 - g, y0 - g), (x1 + g, y0 - g), (x1 + g, y1 + g), (x0 - g, y1 + g)]),
                    vec![],
                );
                if !p.shape.contains(&grown) {
                    continue;
                }
                if !super::inset_attach::clear_of_members(ctx, p.main, &[rect]) {
                    why = "every place on the plane would cross a linear member on it".to_string();
                    continue;
                }
            }
            let (lo, hi) = (at(x0 + w / 2.0, y0), at(x0 + w / 2.0, y1));
            let centre = (lo + hi) * 0.5;
            let mut top = hi.z + ABOVE_ROOF_M;
            if (p.ridge - hi.z) / fm.v.z.max(1e-6) * cos < 3.0 {
                top = top.max(p.ridge + ABOVE_RIDGE_M);
            }
            let mesh = stack_mesh(material, centre, [along, down], [lo.z - 0.1, top], ctx.cx.opts.detail);
            if constraints {
                let hits = world.hits(&mesh.boxes, &hosts, None);
                if !hits.is_empty() {
                    why = format!(
                        "every place on the plane would collide; the last tried hit {}",
                        describe_hits(&hits, &b.components)
                    );
                    continue;
                }
                world.occupy(&mesh.boxes, b.components.len());
            }
            let boxes: std::sync::Arc<[crate::library::mesh::Obb]> = mesh.boxes.clone().into();
            let stored = ctx.store(None, mesh);
            let instances = vec![Instance { mesh: stored, rot: Quat::IDENTITY, t: Vec3::ZERO }];
            let name = format!("face_{:03}_chimney_{}", p.main, k + 1);
            return Ok(Component::unslotted(name, p.main, "chimney", instances, boxes, hosts));
        }
    }
    Err(why)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::ParamTable;
    use crate::roles::RoleTable;

    #[test]
    fn stacks_are_spread_and_built_of_masonry() {
        assert_eq!(preferred(0, 1), 0.25);
        assert_eq!([preferred(0, 2), preferred(1, 2)], [0.25, 0.75]);
        let lib = Library::shipped(&RoleTable::shipped(), &ParamTable::shipped()).expect("the shipped library");
        assert_eq!(stack_material("brick_yellow~aabbcc", &lib), "brick_yellow~aabbcc");
        assert_eq!(stack_material("granite", &lib), "granite");
        assert_eq!(stack_material("concrete", &lib), "concrete");
        assert_eq!(stack_material("plaster_lime", &lib), "brick_red");
        assert_eq!(stack_material("oak", &lib), "brick_red");
        assert_eq!(stack_material("no_such_material", &lib), "brick_red");
    }

    #[test]
    fn a_stack_gets_pots_and_a_cap_above_low_detail() {
        let mesh = |d| stack_mesh("brick_red", DVec3::ZERO, [DVec3::X, -DVec3::Y], [0.0, 2.0], d);
        let (low, medium, high) = (mesh(Detail::Low), mesh(Detail::Medium), mesh(Detail::High));
        assert_eq!(low.boxes.len(), 2, "a body and its cap");
        assert_eq!(medium.boxes.len(), 4, "and two pots");
        assert!(high.triangle_count() > medium.triangle_count() && medium.triangle_count() > low.triangle_count());
        assert!(medium.tris.contains_key("tile_terracotta"));
        // The pots stand on the cap, whose top is the stack's.
        let top = medium.boxes.iter().flat_map(|o| o.corners()).map(|c| c.z).fold(f32::MIN, f32::max);
        assert!((top - 2.35).abs() < 1e-3, "{top}");
    }
}

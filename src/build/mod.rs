//! Instantiation (paper §3.3, appendix B–C): every active slot retrieves its Top-K assets by the
//! joint score, is placed under hard constraints and built by its role's operator; the result is a
//! [`Building`] of components with meshes (shared where repeated), ready for the glTF writer.
//!
//! Order (the paper's): surfaces (SurfaceReplace), openings and windows (InsetAttach), pillars
//! (SupportAttach), beams, braces and pipes (EdgeAttach / Sweep), railings (RepeatAlong). Per slot
//! the candidates are tried best first; the first that satisfies every constraint is placed, else
//! the role's default asset (also at a reduced size), else the slot is reported infeasible. Pure.

pub mod bench;
pub mod glb;
pub mod mesh;
pub mod score;
pub mod world;

use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

use geo::{Contains, Coord, LineString, Polygon};
use glam::{DVec2, DVec3, Mat3, Quat, Vec3};
use serde::Serialize;

use crate::attrs::{Attributes, SlotAttributes};
use crate::graph::Graph;
use crate::library::text::Query;
use crate::library::{Asset, Geometry, Library};
use crate::params::{ParamTable, ParamValue};
use crate::roles::{Operator, RoleTable};
use crate::shell::Shell;
use crate::spec::SlotKind;
use mesh::{Mesh, Obb, number};
use score::{Scored, Weights};
use world::{Hit, World};

/// ε_s: how far a support anchor may lie from its supporting surface (m).
pub const EPS_SUPPORT: f64 = 1e-3;
/// How far below a pillar's foot a support is looked for and the pillar extended to it (m).
pub const SUPPORT_REACH: f64 = 0.5;

#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// The hard constraints (containment, support, collisions). Off: the best candidate is placed
    /// at the slot's full size with no test — the paper's ablation.
    pub constraints: bool,
    pub top_k: usize,
    pub weights: Weights,
}

impl Default for Options {
    fn default() -> Self {
        Options { constraints: true, top_k: 5, weights: Weights::default() }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum State {
    Placed,
    Fallback,
    Infeasible,
}

/// One mesh placed by a transform (in the building's local frame, Z up).
#[derive(Debug, Clone)]
pub struct Instance {
    pub mesh: usize,
    pub rot: Quat,
    pub t: Vec3,
}

/// A built component: what made it and where its geometry is.
#[derive(Debug, Clone)]
pub struct Component {
    /// `face_042_window`, `edge_017_beam`.
    pub name: String,
    pub kind: SlotKind,
    pub slot: usize,
    pub role: String,
    pub prob: f64,
    pub asset: String,
    pub scored: Scored,
    pub theta: BTreeMap<String, ParamValue>,
    pub fallback: bool,
    /// The component's own geometry (one instance, or one per railing unit).
    pub instances: Vec<Instance>,
    /// Geometry in the building frame that belongs to this slot alone (a wall left around an
    /// inset window).
    pub surround: Option<usize>,
    /// The part boxes in the building frame (for the collision report).
    pub boxes: Vec<Obb>,
    /// Faces it may touch: its host, the faces at its ends.
    pub hosts: BTreeSet<usize>,
}

#[derive(Debug, Clone, Serialize)]
pub struct SlotReport {
    pub id: usize,
    pub kind: SlotKind,
    pub role: String,
    pub asset: Option<String>,
    pub score: Option<f64>,
    pub state: State,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnostic {
    pub code: &'static str,
    pub severity: &'static str,
    /// `face 12`, `edge 40`.
    pub slot: Option<String>,
    pub message: String,
}

/// The built building.
#[derive(Debug, Clone)]
pub struct Building {
    pub meshes: Vec<Mesh>,
    pub components: Vec<Component>,
    pub slots: Vec<SlotReport>,
    pub diagnostics: Vec<Diagnostic>,
    /// Non-Collision Rate: share of placed (non-surface) components with no illegal intersection.
    pub ncr: f64,
    pub colliding: Vec<String>,
    pub timings_ms: BTreeMap<String, f64>,
    pub origin: DVec3,
    /// Each mesh's sharing key (a mesh with a key is fully determined by it).
    pub mesh_keys: Vec<Option<String>>,
    /// Per slot, what its placement depended on and how it ended: the next build of the same
    /// shell reuses it when nothing it depends on changed (see [`build_with`]).
    pub records: BTreeMap<(SlotKind, usize), SlotRecord>,
    /// Slots placed afresh in this build and slots whose record was reused.
    pub recomputed: usize,
    pub reused: usize,
}

/// What one slot's placement read, and its outcome.
#[derive(Debug, Clone)]
pub struct SlotRecord {
    /// Everything the slot's retrieval and operators read besides the occupancy: its role, θ_i,
    /// pin, the role's text, the options, the wall finish and the active members at its vertices.
    key: String,
    /// The union of the boxes of every candidate tested against the occupancy.
    probe: Option<(Vec3, Vec3)>,
    /// The components placed before it whose boxes reach into `probe`: fingerprints of their
    /// names and boxes.
    seen: Vec<u64>,
    report: SlotReport,
    /// Its component's index in the building, or the diagnostic that says why there is none.
    outcome: Result<usize, Diagnostic>,
}

impl Building {
    pub fn triangle_count(&self) -> usize {
        self.components.iter().flat_map(|c| c.instances.iter().map(|i| i.mesh).chain(c.surround)).map(|m| self.meshes[m].triangle_count()).sum()
    }
}

fn v3(p: DVec3) -> Vec3 {
    p.as_vec3()
}

fn slot_name(kind: SlotKind, id: usize, role: &str) -> String {
    match kind {
        SlotKind::Face => format!("face_{id:03}_{role}"),
        SlotKind::Edge => format!("edge_{id:03}_{role}"),
    }
}

fn slot_label(kind: SlotKind, id: usize) -> String {
    match kind {
        SlotKind::Face => format!("face {id}"),
        SlotKind::Edge => format!("edge {id}"),
    }
}

struct Ctx<'a> {
    shell: &'a Shell,
    g: &'a Graph,
    lib: &'a Library,
    params: &'a ParamTable,
    opts: Options,
    /// Faces at each vertex.
    vertex_faces: Vec<Vec<usize>>,
    /// Active linear members (pillar, beam, brace) per vertex.
    members_at: BTreeMap<u32, Vec<usize>>,
    /// The half width of the active linear member on an edge.
    member_half: BTreeMap<usize, f32>,
    edge_role: BTreeMap<usize, String>,
    wall_material: String,
    meshes: Vec<Mesh>,
    keys: Vec<Option<String>>,
    mesh_keys: BTreeMap<String, usize>,
    /// Union of the boxes tested for the slot being placed.
    probe: Option<(Vec3, Vec3)>,
    /// Active edges at each vertex with their roles (for slot keys).
    edges_at: BTreeMap<u32, Vec<usize>>,
}

impl Ctx<'_> {
    fn store(&mut self, key: Option<String>, m: Mesh) -> usize {
        if let Some(k) = &key {
            if let Some(&i) = self.mesh_keys.get(k) {
                return i;
            }
        }
        self.meshes.push(m);
        let i = self.meshes.len() - 1;
        if let Some(k) = &key {
            self.mesh_keys.insert(k.clone(), i);
        }
        self.keys.push(key);
        i
    }

    /// The active edges (not `null`) lying on face `f`'s plane (both ends within 0.3 m of it).
    fn plane_members(&self, f: usize) -> Vec<usize> {
        let fm = &self.g.faces[f];
        let near = |v: u32| (self.shell.vertices[v as usize] - fm.origin).dot(fm.normal).abs() <= 0.3;
        self.edge_role.iter().filter(|(e, r)| r.as_str() != "null" && self.shell.edges[**e].v.iter().all(|&v| near(v))).map(|(e, _)| *e).collect()
    }

    /// A mesh of an earlier build, stored as a fresh build would store it.
    fn store_from(&mut self, prev: &Building, m: usize) -> usize {
        let key = prev.mesh_keys.get(m).cloned().flatten();
        if let Some(&i) = key.as_ref().and_then(|k| self.mesh_keys.get(k)) {
            return i;
        }
        self.store(key, prev.meshes[m].clone())
    }

    /// Everything slot `s`'s placement reads besides the occupancy, as text.
    fn slot_key(&self, s: &SlotAttributes, query_key: &str) -> String {
        use std::fmt::Write;
        let mut k = format!("{:?}|{}|{}|{:x}|{:?}|{}|{:?}|{query_key}", s.kind, s.id, s.role, s.prob.to_bits(), s.asset, serde_json::to_string(&s.theta_i).unwrap_or_default(), self.opts);
        let member = |k: &mut String, e: usize| {
            let _ = write!(k, "[{e} {:?} {:?}]", self.edge_role.get(&e), self.member_half.get(&e).map(|h| h.to_bits()));
        };
        match s.kind {
            SlotKind::Face => {
                if matches!(s.role.as_str(), "window" | "opening") {
                    k += &self.wall_material;
                    // Shutters keep clear of the members on the wall's plane.
                    k += "|plane";
                    for e in self.plane_members(s.id) {
                        member(&mut k, e);
                    }
                }
                for &e in &self.shell.faces[s.id].edges {
                    member(&mut k, e as usize);
                }
            }
            SlotKind::Edge => {
                for v in self.shell.edges[s.id].v {
                    k += "|";
                    for &e in self.edges_at.get(&v).into_iter().flatten() {
                        member(&mut k, e);
                    }
                }
            }
        }
        k
    }

    /// A face's polygon as a mesh in the building frame.
    fn surface_mesh(&self, f: usize, material: &str) -> Mesh {
        ring_mesh(&face_rings(self.shell, f), self.g.faces[f].normal, material)
    }

    fn edge_hosts(&self, e: usize) -> BTreeSet<usize> {
        let edge = &self.shell.edges[e];
        let mut h: BTreeSet<usize> = edge.faces.iter().map(|&f| f as usize).collect();
        for v in edge.v {
            h.extend(self.vertex_faces[v as usize].iter().copied());
        }
        h
    }
}

fn face_rings(shell: &Shell, f: usize) -> Vec<Vec<DVec3>> {
    shell.faces[f].rings.iter().map(|r| r.iter().map(|&v| shell.vertices[v as usize]).collect()).collect()
}

/// The triangles of a planar polygon with holes, in f32.
fn ring_triangles(rings: &[Vec<DVec3>], normal: DVec3) -> Vec<[Vec3; 3]> {
    let flat: Vec<DVec3> = rings.iter().flatten().copied().collect();
    crate::geom::triangulate(rings, normal).into_iter().map(|t| t.map(|i| v3(flat[i]))).collect()
}

fn ring_mesh(rings: &[Vec<DVec3>], normal: DVec3, material: &str) -> Mesh {
    let mut m = Mesh::default();
    for t in ring_triangles(rings, normal) {
        m.tri(material, t);
    }
    m
}

/// Shell triangles with their face ids, in the building frame.
fn shell_triangles(shell: &Shell, g: &Graph) -> Vec<([Vec3; 3], usize)> {
    (0..shell.faces.len()).flat_map(|f| ring_triangles(&face_rings(shell, f), g.faces[f].normal).into_iter().map(move |t| (t, f))).collect()
}

/// The joint score of asset `i` for a slot of `role` with θ_i and dimensions d_i, and θ_{i,a}.
fn score_asset(lib: &Library, params: &ParamTable, w: &Weights, role: &str, theta_i: &BTreeMap<String, ParamValue>, d_i: &[f64], query: &Query, i: usize) -> (Scored, BTreeMap<String, ParamValue>) {
    let a = &lib.assets[i];
    let theta_ia = score::provided(a, role, theta_i, params);
    let pg = score::phi_geom(d_i, &asset_dims(a, role), w);
    let pp = score::phi_param(role, theta_i, &theta_ia, params);
    (score::combine(lib.text.phi(query, i), pg, pp, w), theta_ia)
}

/// The Top-K candidates of a slot, best first (ties by catalog order), each with θ_{i,a}.
fn candidates(ctx: &Ctx, slot: &SlotAttributes, query: &Query) -> Vec<(usize, Scored, BTreeMap<String, ParamValue>)> {
    let d_i = slot_dims(ctx, slot);
    let mut out: Vec<(usize, Scored, BTreeMap<String, ParamValue>)> = ctx
        .lib
        .for_role(&slot.role)
        .filter(|(_, a)| slot.asset.as_ref().is_none_or(|pin| &a.id == pin))
        .map(|(i, _)| {
            let (sc, theta_ia) = score_asset(ctx.lib, ctx.params, &ctx.opts.weights, &slot.role, &slot.theta_i, &d_i, query, i);
            (i, sc, theta_ia)
        })
        .collect();
    out.sort_by(|a, b| b.1.score.total_cmp(&a.1.score).then(a.0.cmp(&b.0)));
    out.truncate(ctx.opts.top_k.max(1));
    out
}

/// d_i: the slot's dimensions on the axes its role fixes (see `score`).
fn slot_dims(ctx: &Ctx, s: &SlotAttributes) -> Vec<f64> {
    let t = &s.theta_i;
    match (s.kind, s.role.as_str()) {
        (SlotKind::Face, "window" | "opening") => vec![ctx.g.faces[s.id].width_u, ctx.g.faces[s.id].height_v],
        (SlotKind::Face, _) => vec![],
        (_, "pillar") => {
            let r = number(t, "radius_or_width_m", 0.15);
            let side = if matches!(t.get("cross_section"), Some(ParamValue::Text(x)) if x == "circular") { 2.0 * r } else { r };
            vec![side, ctx.g.edges[s.id].length]
        }
        (_, "beam") => vec![number(t, "width_m", 0.15), number(t, "depth_m", 0.2)],
        (_, "diagonal_brace") => vec![number(t, "width_m", 0.15); 2],
        (_, "pipe") => vec![2.0 * number(t, "radius_m", 0.05); 2],
        (_, "railing") => vec![number(t, "post_spacing_m", 1.2), number(t, "height_m", 1.0)],
        _ => vec![],
    }
}

/// d_a on the same axes as [`slot_dims`]: a railing's unit replaces its width.
fn asset_dims(a: &Asset, role: &str) -> Vec<f64> {
    match role {
        "empty_wall" | "floor" | "flat_roof" | "sloped_roof" => vec![],
        "railing" => vec![a.unit_length_m.unwrap_or(a.size[0]), a.size[1]],
        _ => vec![a.size[0], a.size[1]],
    }
}

/// The role's text T_i: family, materials and style tags from θ_r.
pub fn role_text(attrs: &Attributes, role: &str) -> String {
    attrs
        .theta_r
        .get(role)
        .map(|r| {
            let s = &r.semantic_attributes;
            format!("{} {} {}", s.family, s.materials.join(" "), s.style_tags.join(" "))
        })
        .unwrap_or_default()
}

fn role_query(lib: &Library, attrs: &Attributes, role: &str) -> Query {
    lib.text.embed(&role_text(attrs, role))
}

/// Builds the building. `attrs` holds every active slot with θ_i (from [`crate::attrs::resolve`]).
pub fn build(shell: &Shell, g: &Graph, attrs: &Attributes, lib: &Library, roles: &RoleTable, params: &ParamTable, opts: Options) -> Building {
    build_with(shell, g, attrs, lib, roles, params, opts, None)
}

/// [`build`], reusing the slots of `prev` — an earlier build of the same shell, graph and
/// library — whose placement cannot have changed: a slot is placed afresh only when its key
/// (role, θ_i, pin, the role's text, the options, the wall finish, the active members at its
/// vertices) differs, or when the components placed before it that reach into the region its
/// candidates were tested in differ. Otherwise its component (or its diagnostic) is taken as it
/// was. The result equals a fresh build exactly: placement is a function of the slot's key and
/// of the occupancy inside that region.
#[allow(clippy::too_many_arguments)]
pub fn build_with(shell: &Shell, g: &Graph, attrs: &Attributes, lib: &Library, roles: &RoleTable, params: &ParamTable, opts: Options, prev: Option<&Building>) -> Building {
    let t0 = Instant::now();
    let mut timings = BTreeMap::new();
    let mut vertex_faces = vec![Vec::new(); shell.vertices.len()];
    for (fi, f) in shell.faces.iter().enumerate() {
        for r in &f.rings {
            for &v in r {
                if vertex_faces[v as usize].last() != Some(&fi) {
                    vertex_faces[v as usize].push(fi);
                }
            }
        }
    }
    let mut members_at: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    let mut edges_at: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    let mut edge_role = BTreeMap::new();
    let mut member_half = BTreeMap::new();
    for s in attrs.slots.iter().filter(|s| s.kind == SlotKind::Edge) {
        edge_role.insert(s.id, s.role.clone());
        for v in shell.edges[s.id].v {
            edges_at.entry(v).or_default().push(s.id);
        }
        let half = match s.role.as_str() {
            "pillar" => {
                let r = number(&s.theta_i, "radius_or_width_m", 0.15);
                if matches!(s.theta_i.get("cross_section"), Some(ParamValue::Text(x)) if x == "circular") { r * 1.35 } else { r / 2.0 * 1.35 * std::f64::consts::SQRT_2 }
            }
            // Swept members stand 0.6 of their depth proud of the surface (see `edge_attach`).
            "beam" => (number(&s.theta_i, "width_m", 0.15) / 2.0).max(0.6 * number(&s.theta_i, "depth_m", 0.2)),
            "diagonal_brace" => 0.6 * number(&s.theta_i, "width_m", 0.15),
            _ => continue,
        };
        member_half.insert(s.id, half as f32);
        for v in shell.edges[s.id].v {
            members_at.entry(v).or_default().push(s.id);
        }
    }
    // The wall finish for reveals and for walls left around windows: the style's best wall asset.
    let wall_query = role_query(lib, attrs, "empty_wall");
    let wall_theta = attrs.theta_r.get("empty_wall").map(|r| r.procedural_params_theta_r.clone()).unwrap_or_default();
    let wall_asset = lib
        .for_role("empty_wall")
        .map(|(i, _)| (i, score_asset(lib, params, &opts.weights, "empty_wall", &wall_theta, &[], &wall_query, i).0.score))
        .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
        .map(|(i, _)| i);
    let wall_material = wall_asset.map(|i| lib.assets[i].material("surface")).unwrap_or_else(|| "plaster_lime".into());
    let mut ctx = Ctx { shell, g, lib, params, opts, vertex_faces, members_at, member_half, edge_role, wall_material, meshes: Vec::new(), keys: Vec::new(), mesh_keys: BTreeMap::new(), probe: None, edges_at };
    let mut queries: BTreeMap<String, Query> = BTreeMap::new();
    for s in &attrs.slots {
        queries.entry(s.role.clone()).or_insert_with(|| role_query(lib, attrs, &s.role));
    }
    // The role's text as part of each slot's key (exact bits).
    let query_keys: BTreeMap<&String, String> = queries.iter().map(|(r, q)| (r, q.key())).collect();
    timings.insert("prepare".to_string(), t0.elapsed().as_secs_f64() * 1e3);

    // Retrieval and placement, in the paper's order.
    let t1 = Instant::now();
    let mut t_retrieve = 0.0;
    let tris = shell_triangles(shell, g);
    let mut world = World::new(tris.clone());
    let mut pin_diags = Vec::new();
    for s in &attrs.slots {
        if let (Some(pin), false) = (&s.asset, lib.for_role(&s.role).any(|(_, a)| s.asset.as_ref() == Some(&a.id))) {
            let serves = lib.get(pin).map(|a| a.roles.join(", ")).unwrap_or_else(|| "no role".into());
            pin_diags.push(Diagnostic { code: "asset-role-mismatch", severity: "warning", slot: Some(slot_label(s.kind, s.id)), message: format!("{} is a {} slot but the pinned asset '{pin}' serves {serves}: the role's default is used", slot_label(s.kind, s.id), s.role) });
        }
    }
    let mut b = Building { meshes: Vec::new(), components: Vec::new(), slots: Vec::new(), diagnostics: pin_diags, ncr: 1.0, colliding: Vec::new(), timings_ms: BTreeMap::new(), origin: shell.origin, mesh_keys: Vec::new(), records: BTreeMap::new(), recomputed: 0, reused: 0 };
    let rank = |s: &SlotAttributes| -> u8 {
        let op = match s.kind {
            SlotKind::Face => roles.face_index(&s.role).map(|i| roles.face[i].operator),
            SlotKind::Edge => roles.edge_index(&s.role).map(|i| roles.edge[i].operator),
        };
        match op {
            Some(Operator::SurfaceReplace | Operator::MaterialOverlay) => 0,
            Some(Operator::InsetAttach) => 1,
            Some(Operator::SupportAttach) => 2,
            Some(Operator::EdgeAttach | Operator::Sweep) => 3,
            Some(Operator::RepeatAlong) => 4,
            _ => 5,
        }
    };
    let mut order: Vec<usize> = (0..attrs.slots.len()).collect();
    order.sort_by_key(|&i| (rank(&attrs.slots[i]), attrs.slots[i].kind, attrs.slots[i].id));
    let mut built_faces = BTreeSet::new();
    // Per placed component, a fingerprint of its name and boxes (for `seen`).
    let mut fps: Vec<u64> = Vec::new();
    for i in order {
        let s = &attrs.slots[i];
        if rank(s) == 5 {
            continue;
        }
        let slot_key = ctx.slot_key(s, &query_keys[&s.role]);
        // Reuse: same key, and the same components around the region its candidates were tested in.
        if let Some(rec) = prev.and_then(|p| p.records.get(&(s.kind, s.id))) {
            if rec.key == slot_key && seen(&world, &fps, rec.probe) == rec.seen {
                let p = prev.expect("a record comes from prev");
                match &rec.outcome {
                    Ok(ci) => {
                        let mut c = p.components[*ci].clone();
                        for inst in &mut c.instances {
                            inst.mesh = ctx.store_from(p, inst.mesh);
                        }
                        c.surround = c.surround.map(|m| ctx.store_from(p, m));
                        let idx = b.components.len();
                        if opts.constraints {
                            world.occupy(&c.boxes, idx);
                        }
                        if s.kind == SlotKind::Face {
                            built_faces.insert(s.id);
                        }
                        fps.push(fingerprint(&c));
                        b.components.push(c);
                        b.records.insert((s.kind, s.id), SlotRecord { outcome: Ok(idx), ..rec.clone() });
                    }
                    Err(d) => {
                        b.diagnostics.push(d.clone());
                        b.records.insert((s.kind, s.id), rec.clone());
                    }
                }
                b.slots.push(rec.report.clone());
                b.reused += 1;
                continue;
            }
        }
        b.recomputed += 1;
        ctx.probe = None;
        let tr = Instant::now();
        let cands = candidates(&ctx, s, &queries[&s.role]);
        t_retrieve += tr.elapsed().as_secs_f64() * 1e3;
        let mut tried: Vec<(usize, Scored, BTreeMap<String, ParamValue>, bool)> = cands.into_iter().map(|(a, sc, t)| (a, sc, t, false)).collect();
        if opts.constraints {
            if let Some(d) = lib.default_for(&s.role) {
                let (sc, ta) = score_asset(lib, params, &opts.weights, &s.role, &s.theta_i, &slot_dims(&ctx, s), &queries[&s.role], d);
                tried.push((d, sc, ta, true));
            }
        } else {
            tried.truncate(1);
        }
        let mut last_fail = Failure::Empty;
        let mut done = false;
        for (ai, sc, theta_ia, is_fallback) in tried {
            let asset = &lib.assets[ai];
            match place(&mut ctx, &world, s, asset, &theta_ia, is_fallback) {
                Ok(mut c) => {
                    let idx = b.components.len();
                    let seen_now = seen(&world, &fps, ctx.probe);
                    if opts.constraints {
                        world.occupy(&c.boxes, idx);
                    }
                    c.asset = asset.id.clone();
                    c.scored = sc;
                    c.prob = s.prob;
                    c.fallback = is_fallback;
                    let state = if is_fallback { State::Fallback } else { State::Placed };
                    let report = SlotReport { id: s.id, kind: s.kind, role: s.role.clone(), asset: Some(asset.id.clone()), score: Some(crate::geom::round6(sc.score)), state };
                    b.records.insert((s.kind, s.id), SlotRecord { key: slot_key.clone(), probe: ctx.probe, seen: seen_now, report: report.clone(), outcome: Ok(idx) });
                    b.slots.push(report);
                    if s.kind == SlotKind::Face {
                        built_faces.insert(s.id);
                    }
                    fps.push(fingerprint(&c));
                    b.components.push(c);
                    done = true;
                    break;
                }
                Err(f) => last_fail = f,
            }
        }
        if !done {
            let label = slot_label(s.kind, s.id);
            let (code, message) = match &last_fail {
                Failure::Collides(h) => ("collision", format!("{label} ({}): every candidate collides with {}", s.role, describe_hits(h, &b.components))),
                Failure::Floating(why) => ("floating-component", format!("{label} ({}): {why}", s.role)),
                Failure::DoesNotFit(why) => ("infeasible-slot", format!("{label} ({}): {why}", s.role)),
                Failure::Empty => ("infeasible-slot", format!("{label} ({}): no asset in the library serves this role", s.role)),
            };
            let d = Diagnostic { code, severity: "warning", slot: Some(label), message };
            let report = SlotReport { id: s.id, kind: s.kind, role: s.role.clone(), asset: None, score: None, state: State::Infeasible };
            b.records.insert((s.kind, s.id), SlotRecord { key: slot_key, probe: ctx.probe, seen: seen(&world, &fps, ctx.probe), report: report.clone(), outcome: Err(d.clone()) });
            b.diagnostics.push(d);
            b.slots.push(report);
        }
    }
    timings.insert("retrieve".to_string(), t_retrieve);
    // Faces no slot built (an infeasible window, a role switched off) keep the shell's surface.
    for f in 0..shell.faces.len() {
        if built_faces.contains(&f) {
            continue;
        }
        let m = ctx.surface_mesh(f, &ctx.wall_material.clone());
        let mesh = ctx.store(None, m);
        b.components.push(Component {
            name: format!("face_{f:03}_shell"),
            kind: SlotKind::Face,
            slot: f,
            role: "shell".into(),
            prob: 0.0,
            asset: String::new(),
            scored: Scored { score: 0.0, phi_text: 0.0, phi_geom: 0.0, phi_param: 0.0 },
            theta: BTreeMap::new(),
            fallback: false,
            instances: vec![Instance { mesh, rot: Quat::IDENTITY, t: Vec3::ZERO }],
            surround: None,
            boxes: Vec::new(),
            hosts: BTreeSet::new(),
        });
    }
    timings.insert("place".to_string(), t1.elapsed().as_secs_f64() * 1e3);

    // The collision report: every placed component against the shell and every other one.
    let t2 = Instant::now();
    let mut check = World::new(tris);
    for (i, c) in b.components.iter().enumerate() {
        check.occupy(&c.boxes, i);
    }
    let mut placed = 0usize;
    let mut colliding = Vec::new();
    for (i, c) in b.components.iter().enumerate() {
        if c.boxes.is_empty() {
            continue;
        }
        placed += 1;
        let hits = check.hits(&c.boxes, &c.hosts, Some(i));
        if !hits.is_empty() {
            colliding.push(c.name.clone());
            if !opts.constraints {
                b.diagnostics.push(Diagnostic { code: "collision", severity: "warning", slot: Some(slot_label(c.kind, c.slot)), message: format!("{} collides with {}", c.name, describe_hits(&hits, &b.components)) });
            }
        }
    }
    b.ncr = if placed == 0 { 1.0 } else { 1.0 - colliding.len() as f64 / placed as f64 };
    b.colliding = colliding;
    timings.insert("verify".to_string(), t2.elapsed().as_secs_f64() * 1e3);
    b.meshes = ctx.meshes;
    b.mesh_keys = ctx.keys;
    b.timings_ms = timings;
    b
}

/// A component's name and boxes as one number (SipHash with fixed keys: the same in every run).
fn fingerprint(c: &Component) -> u64 {
    use std::hash::{Hash, Hasher};
    #[allow(deprecated)]
    let mut h = std::hash::SipHasher::new();
    c.name.hash(&mut h);
    for b in &c.boxes {
        for x in b.centre.to_array().into_iter().chain(b.half.to_array()).chain(b.rot.to_array()) {
            x.to_bits().hash(&mut h);
        }
    }
    h.finish()
}

/// The fingerprints of the components placed so far whose boxes reach into `probe`, sorted.
fn seen(world: &World, fps: &[u64], probe: Option<(Vec3, Vec3)>) -> Vec<u64> {
    let Some((lo, hi)) = probe else { return Vec::new() };
    let mut out: Vec<u64> = world.owners_in(lo, hi).into_iter().map(|o| fps[o]).collect();
    out.sort_unstable();
    out
}

fn describe_hits(h: &BTreeSet<Hit>, comps: &[Component]) -> String {
    // Faces by id, then components by name (not by index, which depends on what was placed before).
    let mut comp_names: Vec<String> = h.iter().filter_map(|x| if let Hit::Component(c) = x { Some(comps.get(*c).map_or_else(|| format!("component {c}"), |c| c.name.clone())) } else { None }).collect();
    comp_names.sort();
    let names: Vec<String> = h.iter().filter_map(|x| if let Hit::Face(f) = x { Some(format!("face {f}")) } else { None }).chain(comp_names).take(4).collect();
    let more = h.len().saturating_sub(4);
    if more > 0 { format!("{} and {more} more", names.join(", ")) } else { names.join(", ") }
}

enum Failure {
    Empty,
    DoesNotFit(String),
    Floating(String),
    Collides(BTreeSet<Hit>),
}

fn blank(kind: SlotKind, slot: usize, role: &str, theta: &BTreeMap<String, ParamValue>) -> Component {
    Component {
        name: slot_name(kind, slot, role),
        kind,
        slot,
        role: role.to_string(),
        prob: 0.0,
        asset: String::new(),
        scored: Scored { score: 0.0, phi_text: 0.0, phi_geom: 0.0, phi_param: 0.0 },
        theta: theta.clone(),
        fallback: false,
        instances: Vec::new(),
        surround: None,
        boxes: Vec::new(),
        hosts: BTreeSet::new(),
    }
}

/// A mesh's sharing key: everything its generator reads (sizes by their exact bits).
fn key(asset: &Asset, theta: &BTreeMap<String, ParamValue>, dims: &[f32]) -> String {
    let d: Vec<String> = dims.iter().map(|x| format!("{:x}", x.to_bits())).collect();
    format!("{}|{}|{}", asset.id, d.join(","), serde_json::to_string(theta).unwrap_or_default())
}

/// The frame rotation taking local x, y, z to the given world axes (orthonormal, right-handed).
fn frame(x: DVec3, y: DVec3, z: DVec3) -> Quat {
    Quat::from_mat3(&Mat3::from_cols(v3(x), v3(y), v3(z))).normalize()
}

/// The last step of every operator: the parts' boxes moved into place and, under the
/// constraints, tested against the occupancy; then the meshes stored (shared by key) and the
/// component made.
fn commit(ctx: &mut Ctx, world: &World, s: &SlotAttributes, theta: &BTreeMap<String, ParamValue>, parts: Vec<(Option<String>, Mesh, Vec3)>, rot: Quat, hosts: BTreeSet<usize>) -> Result<Component, Failure> {
    let boxes: Vec<Obb> = parts.iter().flat_map(|(_, m, t)| m.boxes.iter().map(move |b| b.transformed(rot, *t))).collect();
    if ctx.opts.constraints {
        for o in &boxes {
            let (lo, hi) = world::bounds(o);
            ctx.probe = Some(ctx.probe.map_or((lo, hi), |(a, b)| (a.min(lo), b.max(hi))));
        }
        let hits = world.hits(&boxes, &hosts, None);
        if !hits.is_empty() {
            return Err(Failure::Collides(hits));
        }
    }
    let mut c = blank(s.kind, s.id, &s.role, theta);
    for (k, m, t) in parts {
        let mesh = ctx.store(k, m);
        c.instances.push(Instance { mesh, rot, t });
    }
    c.boxes = boxes;
    c.hosts = hosts;
    Ok(c)
}

fn place(ctx: &mut Ctx, world: &World, s: &SlotAttributes, asset: &Asset, theta: &BTreeMap<String, ParamValue>, fallback: bool) -> Result<Component, Failure> {
    match (s.kind, s.role.as_str()) {
        (SlotKind::Face, "window" | "opening") => inset_attach(ctx, world, s, asset, theta, fallback),
        (SlotKind::Face, _) => {
            // SurfaceReplace: the face itself in the asset's material (the shell: no collision test).
            let m = ctx.surface_mesh(s.id, &asset.material("surface"));
            commit(ctx, world, s, theta, vec![(None, m, Vec3::ZERO)], Quat::IDENTITY, BTreeSet::from([s.id]))
        }
        (SlotKind::Edge, "pillar") => support_attach(ctx, world, s, asset, theta),
        (SlotKind::Edge, "railing") => repeat_along(ctx, world, s, asset, theta),
        (SlotKind::Edge, _) => edge_attach(ctx, world, s, asset, theta, fallback),
    }
}

fn to_geo(ring: &[DVec2]) -> LineString<f64> {
    LineString::from(ring.iter().map(|p| Coord { x: p.x, y: p.y }).collect::<Vec<_>>())
}

/// InsetAttach: fit the component's outline strictly inside the slot polygon (clear of the
/// linear members on its boundary), recess it, cut its hole (the rest of the slot stays wall).
fn inset_attach(ctx: &mut Ctx, world: &World, s: &SlotAttributes, asset: &Asset, theta: &BTreeMap<String, ParamValue>, fallback: bool) -> Result<Component, Failure> {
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
    let poly = Polygon::new(to_geo(&f.polygon[0]), f.polygon[1..].iter().map(|r| to_geo(r)).collect());
    let (cx, cy) = (f.width_u / 2.0, f.height_v / 2.0);
    let (w0, h0) = if ctx.opts.constraints { (f.width_u - 2.0 * clear, f.height_v - 2.0 * clear) } else { (f.width_u, f.height_v) };
    if w0 < 0.15 || h0 < 0.15 {
        return Err(Failure::DoesNotFit(format!("the slot ({:.2} × {:.2} m) leaves no room inside its {:.2} m clearance", f.width_u, f.height_v, clear)));
    }
    let scales: &[f64] = if !ctx.opts.constraints { &[1.0] } else if fallback { &[1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.33, 0.25] } else { &[1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.33] };
    // Centres to try: the bounding box's, then the polygon's centroid (a triangular slot).
    let mut centres = vec![(cx, cy)];
    if ctx.opts.constraints {
        if let Some(c) = geo::Centroid::centroid(&poly) {
            if (c.x() - cx).abs() + (c.y() - cy).abs() > 1e-3 {
                centres.push((c.x(), c.y()));
            }
        }
    }
    let wall = ctx.wall_material.clone();
    let mut last = Failure::DoesNotFit(format!("no {} outline fits inside the slot polygon", head));
    for (k, &(cx, cy)) in scales.iter().flat_map(|k| centres.iter().map(move |c| (*k, c))) {
        let (w, h) = (w0 * k, h0 * k);
        let y0 = cy - h / 2.0;
        let out2: Vec<DVec2> = mesh::outline(w as f32, h as f32, 0.0, &head).iter().map(|p| DVec2::new(cx + p.x as f64, y0 + p.y as f64)).collect();
        if ctx.opts.constraints && !poly.contains(&Polygon::new(to_geo(&out2), vec![])) {
            continue;
        }
        let local = match &asset.geometry {
            Geometry::Mesh(m) => mesh::fitted(m, Vec3::new(w as f32, h as f32, asset.size[2] as f32), true),
            _ => mesh::opening(asset, theta, w as f32, h as f32, &wall, is_door),
        };
        let rot = frame(f.u, f.v, f.normal);
        let t = v3(f.origin + f.u * cx + f.v * y0);
        let k = key(asset, theta, &[w as f32, h as f32]) + &wall + if is_door { "|door" } else { "" };
        // Shutters, when θ asks for them and the wall beside the window has room: on this wall's
        // plane, clear of its linear members; dropped (θ says so) when they would collide.
        let outline32 = mesh::outline(w as f32, h as f32, 0.0, &head);
        let hj = mesh::jamb_height(&outline32, w as f32);
        let want = !is_door && matches!(theta.get("shutters"), Some(ParamValue::Bool(true))) && matches!(asset.geometry, Geometry::Procedural { .. });
        let tries: &[bool] = match (want, ctx.opts.constraints) {
            (false, _) => &[false],
            (true, false) => &[true],
            (true, true) if shutters_fit(ctx, s.id, cx, y0, w, f64::from(hj)) => &[true, false],
            (true, true) => &[false],
        };
        let mut placed = None;
        for &with in tries {
            let mut parts = vec![(Some(k.clone()), local.clone(), t)];
            if with {
                parts.push((Some(key(asset, theta, &[w as f32, hj]) + "|shutters"), mesh::shutters(asset, w as f32, hj), t));
            }
            match commit(ctx, world, s, theta, parts, rot, BTreeSet::from([s.id])) {
                Ok(mut c) => {
                    if want && !with {
                        c.theta.insert("shutters".into(), ParamValue::Bool(false));
                    }
                    placed = Some(c);
                    break;
                }
                Err(e) => last = e,
            }
        }
        if let Some(mut c) = placed {
            // The wall left around the component: the slot polygon with the footprint cut out.
            let mut rings: Vec<Vec<DVec3>> = f.polygon.iter().map(|r| r.iter().map(|p| f.origin + f.u * p.x + f.v * p.y).collect()).collect();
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
    use geo::{BooleanOps, Intersects};
    let f = &ctx.g.faces[slot];
    let to2 = |p: DVec3| crate::geom::to_2d(p, f.origin, f.u, f.v);
    let on_plane = |p: DVec3| (p - f.origin).dot(f.normal).abs() < 0.01;
    let mut wall = geo::MultiPolygon::new(vec![Polygon::new(to_geo(&f.polygon[0]), f.polygon[1..].iter().map(|r| to_geo(r)).collect())]);
    let mut near: BTreeSet<usize> = BTreeSet::new();
    for &e in &ctx.shell.faces[slot].edges {
        near.extend(ctx.shell.edges[e as usize].faces.iter().map(|&x| x as usize));
    }
    for &n in near.iter().filter(|&&n| n != slot) {
        let g = &ctx.g.faces[n];
        if g.normal.dot(f.normal) < 0.999 || !on_plane(g.centre) {
            continue;
        }
        let rings: Vec<LineString<f64>> = ctx.shell.faces[n].rings.iter().map(|r| to_geo(&r.iter().map(|&v| to2(ctx.shell.vertices[v as usize])).collect::<Vec<_>>())).collect();
        let Some((outer, holes)) = rings.split_first() else { continue };
        wall = wall.union(&Polygon::new(outer.clone(), holes.to_vec()));
    }
    let rect = |x0: f64, x1: f64, grow: f64| Polygon::new(LineString::from(vec![(x0 - grow, y0 - grow), (x1 + grow, y0 - grow), (x1 + grow, y0 + hj + grow), (x0 - grow, y0 + hj + grow)]), vec![]);
    for (a, b) in mesh::shutter_spans(w as f32) {
        let (x0, x1) = (cx + f64::from(a), cx + f64::from(b));
        if !wall.contains(&rect(x0, x1, 0.0)) {
            return false;
        }
        for e in ctx.plane_members(slot) {
            let edge = &ctx.shell.edges[e];
            let (p, q) = (ctx.shell.vertices[edge.v[0] as usize], ctx.shell.vertices[edge.v[1] as usize]);
            let half = ctx.member_half.get(&e).map_or(0.06, |h| f64::from(*h));
            let (p2, q2) = (to2(p), to2(q));
            let line = geo::Line::new(Coord { x: p2.x, y: p2.y }, Coord { x: q2.x, y: q2.y });
            if rect(x0, x1, half + 0.01).intersects(&line) {
                return false;
            }
        }
    }
    true
}

/// SupportAttach: a pillar along its edge, its foot on the supporting surface below (the
/// ground, a slab or a roof within `SUPPORT_REACH`), within ε_s.
fn support_attach(ctx: &mut Ctx, world: &World, s: &SlotAttributes, asset: &Asset, theta: &BTreeMap<String, ParamValue>) -> Result<Component, Failure> {
    let e = &ctx.shell.edges[s.id];
    let (mut p0, mut p1) = (ctx.shell.vertices[e.v[0] as usize], ctx.shell.vertices[e.v[1] as usize]);
    let (mut foot_v, mut top_v) = (e.v[0], e.v[1]);
    if p0.z > p1.z {
        std::mem::swap(&mut p0, &mut p1);
        std::mem::swap(&mut foot_v, &mut top_v);
    }
    let ground = ctx.g.bbox_min.z;
    let mut hosts = ctx.edge_hosts(s.id);
    // The support: the ground, or the highest upward surface under the foot.
    let mut support: Option<(f64, Option<usize>)> = None;
    if (p0.z - ground).abs() <= EPS_SUPPORT {
        support = Some((ground, None));
    }
    if support.is_none() {
        for (fi, fm) in ctx.g.faces.iter().enumerate() {
            if fm.normal.z < 0.7 {
                continue;
            }
            // The plane's height under the foot.
            let z = fm.centre.z - ((p0.x - fm.centre.x) * fm.normal.x + (p0.y - fm.centre.y) * fm.normal.y) / fm.normal.z;
            if z > p0.z + EPS_SUPPORT || z < p0.z - SUPPORT_REACH {
                continue;
            }
            let q = crate::geom::to_2d(DVec3::new(p0.x, p0.y, z), fm.origin, fm.u, fm.v);
            let poly = Polygon::new(to_geo(&fm.polygon[0]), fm.polygon[1..].iter().map(|r| to_geo(r)).collect());
            let inside = geo::Intersects::intersects(&poly, &geo::Point::new(q.x, q.y));
            if inside && support.is_none_or(|(best, _)| z > best) {
                support = Some((z, Some(fi)));
            }
        }
        if support.is_none() && p0.z - ground <= SUPPORT_REACH {
            support = Some((ground, None));
        }
    }
    let foot = match support {
        Some((z, face)) if ctx.opts.constraints => {
            hosts.extend(face);
            // Aligned: the anchor lies on the support plane (dist ≤ ε_s by construction).
            DVec3::new(p0.x, p0.y, z)
        }
        None if ctx.opts.constraints => return Err(Failure::Floating(format!("its foot at {:.2} m has no floor, roof or ground within {SUPPORT_REACH} m below", p0.z - ground))),
        _ => p0,
    };
    let axis = p1 - foot;
    let h = axis.length();
    if h < 0.1 {
        return Err(Failure::DoesNotFit("the edge is too short for a pillar".into()));
    }
    let y = axis / h;
    // Any x across the shaft: in the vertical plane of a leaning pillar, world X for an upright one.
    let x = y.cross(DVec3::Z).cross(y).try_normalize().unwrap_or(DVec3::X);
    let z = x.cross(y).normalize();
    let rot = frame(x, y, z);
    let base = match &asset.geometry {
        Geometry::Procedural { base, .. } => base.clone().unwrap_or_default(),
        _ => String::new(),
    };
    let local = match &asset.geometry {
        Geometry::Mesh(m) => {
            let sz = number(theta, "radius_or_width_m", 0.15) as f32 * 2.0;
            mesh::fitted(m, Vec3::new(sz, h as f32, sz), false)
        }
        _ => mesh::pillar(asset, theta, &base, h as f32),
    };
    // Translated so that the asset's support anchor lands on the foot, on the support.
    let t = v3(foot) - rot * Vec3::from(asset.anchor.map(|x| x as f32));
    commit(ctx, world, s, theta, vec![(Some(key(asset, theta, &[h as f32])), local, t)], rot, hosts)
}

/// The outward direction of an edge: the mean normal of its wall-like faces (of all its faces
/// when none is steep), perpendicular to the edge. A beam where a wall meets a balcony slab
/// lies against the wall, not at 45° between the two.
fn outward(ctx: &Ctx, e: usize, dir: DVec3) -> DVec3 {
    let normals: Vec<DVec3> = ctx.shell.edges[e].faces.iter().map(|&f| ctx.g.faces[f as usize].normal).collect();
    let steep: Vec<DVec3> = normals.iter().copied().filter(|n| n.z.abs() < 0.5).collect();
    let n: DVec3 = if steep.is_empty() { normals.iter().sum() } else { steep.iter().sum() };
    let n = n - dir * n.dot(dir);
    if n.length() > 1e-6 {
        return n.normalize();
    }
    let h = dir.cross(DVec3::Z);
    if h.length() > 1e-6 { h.normalize() } else { DVec3::X }
}

/// EdgeAttach / Sweep: a section swept along the edge, set against its surface, trimmed where it
/// meets a member placed before it (pillars, then beams, then braces and pipes).
fn edge_attach(ctx: &mut Ctx, world: &World, s: &SlotAttributes, asset: &Asset, theta: &BTreeMap<String, ParamValue>, fallback: bool) -> Result<Component, Failure> {
    let e = &ctx.shell.edges[s.id];
    let (a, b) = (ctx.shell.vertices[e.v[0] as usize], ctx.shell.vertices[e.v[1] as usize]);
    let len = a.distance(b);
    if len < 0.05 {
        return Err(Failure::DoesNotFit("the edge is too short".into()));
    }
    let dir = (b - a) / len;
    let n = outward(ctx, s.id, dir);
    let (mut width, mut depth) = match s.role.as_str() {
        "beam" => (number(theta, "width_m", 0.15), number(theta, "depth_m", 0.2)),
        "pipe" => (2.0 * number(theta, "radius_m", 0.05), 2.0 * number(theta, "radius_m", 0.05)),
        _ => (number(theta, "width_m", 0.15), number(theta, "width_m", 0.15)),
    };
    let generator = asset.generator().to_string();
    let section = match theta.get("cross_section") {
        Some(ParamValue::Text(x)) => x.clone(),
        _ => "rectangular".into(),
    };
    let prio = |r: &str| match r {
        "pillar" => 0,
        "beam" => 1,
        _ => 2,
    };
    let my = prio(&s.role);
    let attempts: &[f64] = if fallback && ctx.opts.constraints { &[1.0, 0.6] } else { &[1.0] };
    let mut last = Failure::DoesNotFit("no section fits".into());
    for &k in attempts {
        width *= k;
        depth *= k;
        let half = (width.max(depth) / 2.0) as f32;
        // Trim at each end against earlier members there.
        let mut trim = [0.0f64; 2];
        if ctx.opts.constraints {
            let before = |other: usize| ctx.edge_role.get(&other).is_some_and(|r| (prio(r), other) < (my, s.id));
            trim[0] = joint_trim(ctx, s.id, e.v[0], dir, f64::from(half), &before);
            trim[1] = joint_trim(ctx, s.id, e.v[1], -dir, f64::from(half), &before);
        }
        let l = len - trim[0] - trim[1];
        if l < 0.05 {
            last = Failure::DoesNotFit(format!("trimmed at its joints it would be {:.2} m long", l));
            continue;
        }
        let back = match s.role.as_str() {
            "pipe" => 0.03,
            _ if e.faces.is_empty() => -depth / 2.0,
            _ => -0.4 * depth,
        };
        let y = n.cross(dir).normalize();
        let rot = frame(dir, y, n);
        let t = v3(a + dir * trim[0]);
        let local = match &asset.geometry {
            Geometry::Mesh(m) => {
                let mut f = mesh::fitted(m, Vec3::new(depth as f32, l as f32, width as f32), false);
                // A user's member is modelled standing up (+y): lay it along +x.
                f = f.transformed(Quat::from_rotation_z(-std::f32::consts::FRAC_PI_2), Vec3::ZERO);
                f
            }
            _ => mesh::sweep(asset, &generator, &section, l as f32, width as f32, depth as f32, back as f32),
        };
        let k = key(asset, theta, &[l as f32, width as f32, depth as f32, back as f32]) + &section + &generator;
        match commit(ctx, world, s, theta, vec![(Some(k), local, t)], rot, ctx.edge_hosts(s.id)) {
            Ok(c) => return Ok(c),
            Err(e) => last = e,
        }
    }
    Err(last)
}

/// How far a member leaving vertex `v` along `out_dir` with half width `half` must start to
/// clear the members at `v` that come before it (`before`), never the edge itself.
fn joint_trim(ctx: &Ctx, me: usize, v: u32, out_dir: DVec3, half: f64, before: &dyn Fn(usize) -> bool) -> f64 {
    let here = ctx.shell.vertices[v as usize];
    let mut trim = 0.0f64;
    for &other in ctx.members_at.get(&v).into_iter().flatten() {
        if other == me || !before(other) {
            continue;
        }
        let oh = ctx.member_half[&other];
        let oe = &ctx.shell.edges[other];
        let far = if oe.v[0] == v { oe.v[1] } else { oe.v[0] };
        let od = (ctx.shell.vertices[far as usize] - here).normalize_or_zero();
        let cos = out_dir.dot(od).clamp(-1.0, 1.0);
        if cos < -0.98 {
            continue; // a continuation of this member, pointing away
        }
        let sin = (1.0 - cos * cos).sqrt().max(1e-3);
        trim = trim.max((f64::from(oh) + half * cos.abs()) / sin);
    }
    trim
}

/// A railing's trim against every member at its end.
fn member_trim(ctx: &Ctx, me: usize, v: u32, out_dir: DVec3, half: f64) -> f64 {
    joint_trim(ctx, me, v, out_dir, half, &|_| true)
}

/// RepeatAlong: units of the asset's length along the edge, set back onto the slab it guards; the
/// last unit truncated; at a corner shared with another railing one post serves both (the edge
/// with the smaller id owns it, the other starts clear of it).
fn repeat_along(ctx: &mut Ctx, world: &World, s: &SlotAttributes, asset: &Asset, theta: &BTreeMap<String, ParamValue>) -> Result<Component, Failure> {
    let e = &ctx.shell.edges[s.id];
    let (a, b) = (ctx.shell.vertices[e.v[0] as usize], ctx.shell.vertices[e.v[1] as usize]);
    let len = a.distance(b);
    if len < 0.2 {
        return Err(Failure::DoesNotFit("the edge is too short for a railing".into()));
    }
    let dir = (b - a) / len;
    // Inward: across the upward face it stands on, towards that face's centre.
    let up_face = e.faces.iter().map(|&f| f as usize).filter(|&f| ctx.g.faces[f].normal.z > 0.7).max_by(|x, y| ctx.g.faces[*x].normal.z.total_cmp(&ctx.g.faces[*y].normal.z).then(y.cmp(x)));
    let mut inward = DVec3::ZERO;
    if let Some(f) = up_face {
        let c = ctx.g.faces[f].centre - a;
        let p = c - dir * c.dot(dir);
        let p = DVec3::new(p.x, p.y, 0.0);
        if p.length() > 1e-6 {
            inward = p.normalize();
        }
    }
    let setback = if ctx.opts.constraints { 0.06 } else { 0.0 };
    let height = number(theta, "height_m", 1.0) as f32;
    let infill = match theta.get("infill") {
        Some(ParamValue::Text(x)) => x.clone(),
        _ => "bars".into(),
    };
    let unit = asset.unit_length_m.unwrap_or(1.2).max(0.1);
    // Corners: other railing edges at each end.
    let corner = |v: u32| -> Option<usize> { ctx.edge_role.iter().find(|(id, r)| **id != s.id && r.as_str() == "railing" && ctx.shell.edges[**id].v.contains(&v)).map(|(id, _)| *id) };
    let mut start = a + inward * setback;
    let mut end = b + inward * setback;
    let mut own = [true, true];
    for (k, v) in e.v.iter().enumerate() {
        if let Some(other) = corner(*v) {
            // Meet the other railing's set-back line.
            let oe = &ctx.shell.edges[other];
            let far = if oe.v[0] == *v { oe.v[1] } else { oe.v[0] };
            let here = ctx.shell.vertices[*v as usize];
            let od = (ctx.shell.vertices[far as usize] - here).normalize_or_zero();
            let my_dir = if k == 0 { dir } else { -dir };
            let sin = my_dir.cross(od).z.abs();
            if sin > 0.2 && setback > 0.0 {
                // Both lines are shifted by `setback` into the slab: the corner moves along each by setback·cot(θ/2).
                let cos = my_dir.dot(od).clamp(-1.0, 1.0);
                let half = (cos.acos() / 2.0).tan().max(1e-3);
                let shift = setback / half;
                if k == 0 { start += dir * shift } else { end -= dir * shift }
            }
            own[k] = s.id < other;
        }
    }
    let p = 0.031f64;
    if !own[0] {
        start += dir * (2.0 * p + 0.004);
    }
    if !own[1] {
        end -= dir * (2.0 * p + 0.004);
    }
    // Clear of the members at its ends (a wall's beam where a balcony meets it).
    if ctx.opts.constraints {
        // The end post reaches p back along the run.
        let (t0, t1) = (member_trim(ctx, s.id, e.v[0], dir, 0.04), member_trim(ctx, s.id, e.v[1], -dir, 0.04));
        if t0 > 0.0 {
            start += dir * (t0 + p + 0.005);
        }
        if t1 > 0.0 {
            end -= dir * (t1 + p + 0.005);
        }
    }
    let run = (end - start).dot(dir);
    if run < 0.1 {
        return Err(Failure::DoesNotFit("too short between its corners".into()));
    }
    let z = -inward.normalize_or(dir.cross(DVec3::Z).normalize_or(DVec3::X));
    let y = z.cross(dir).normalize();
    let rot = frame(dir, y, z);
    let n_full = (run / unit).floor() as usize;
    let rest = run - n_full as f64 * unit;
    let mut pieces: Vec<(f64, f64, bool)> = (0..n_full).map(|i| (i as f64 * unit, unit, i > 0 || own[0])).collect();
    if rest > 0.05 {
        pieces.push((n_full as f64 * unit, rest, n_full > 0 || own[0]));
    } else if let Some(last) = pieces.last_mut() {
        last.1 += rest;
    }
    let mut locals = Vec::new();
    for (x0, l, post) in pieces {
        let m = match &asset.geometry {
            Geometry::Mesh(gm) => mesh::fitted(gm, Vec3::new(l as f32, height, 0.06), false).transformed(glam::Quat::IDENTITY, Vec3::new(l as f32 / 2.0, 0.0, 0.0)),
            _ => mesh::railing_unit(asset, &infill, l as f32, height, post),
        };
        locals.push((Some(key(asset, theta, &[l as f32, height, f32::from(u8::from(post))])), m, v3(start + dir * x0)));
    }
    if own[1] {
        let mut m = Mesh::default();
        m.aabox(&asset.material("post"), Vec3::new(-0.03, 0.0, -0.03), Vec3::new(0.03, height - 0.05, 0.03));
        locals.push((Some(format!("{}|endpost|{height:.4}", asset.id)), m, v3(start + dir * run)));
    }
    commit(ctx, world, s, theta, locals, rot, ctx.edge_hosts(s.id))
}

/// How many slots ended in each state, for the human output.
pub fn summary(b: &Building) -> BTreeMap<&'static str, usize> {
    let mut m = BTreeMap::new();
    for s in &b.slots {
        *m.entry(match s.state {
            State::Placed => "placed",
            State::Fallback => "fallback",
            State::Infeasible => "infeasible",
        })
        .or_default() += 1;
    }
    m
}

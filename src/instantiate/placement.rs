//! The slot loop and the one commit step. Every active slot, in the paper's operator order
//! (surfaces, openings and windows, pillars, beams/braces/pipes, railings), retrieves its Top-K
//! candidates (`retrieval`), and each candidate, best first, is built by its role's operator
//! (`surface_replace`, `inset_attach`, `support_attach`, `edge_attach`, `repeat_along`). Every
//! operator ends in [`commit`]: the parts' boxes moved into place, tested against the occupancy
//! under the constraints, the meshes stored (shared by key). A slot whose key and surroundings
//! are unchanged since the previous build is taken from it. Then the collision report (NCR).

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::sync::Arc;
use std::time::Instant;

use geo::{Coord, LineString};
use glam::{DVec2, DVec3, Mat3, Quat, Vec3};

use super::edge_attach::edge_attach;
use super::inset_attach::inset_attach;
use super::repeat_along::repeat_along;
use super::retrieval::{Ranked, Ranker, joint_score, role_query, slot_dims};
use super::score::Scored;
use super::support_attach::support_attach;
use super::surface_replace::surface_replace;
use super::world::{self, Hit, World};
use super::{Building, Component, Context, Diagnostic, Instance, Recorded, SlotRecord, SlotReport, State};
use crate::attrs::{Attributes, SlotAttributes};
use crate::graph::Graph;
use crate::library::Asset;
use crate::library::mesh::{Mesh, Obb, number};
use crate::library::text::Query;
use crate::params::ParamValue;
use crate::recipe::SlotKind;
use crate::roles::Operator;
use crate::shell::Shell;

/// One build's placement state: its inputs, what the operators read about a slot's
/// neighbourhood (faces at vertices, the active members and their widths), the meshes stored so
/// far and the region the current slot's candidates were tested in.
pub(super) struct Ctx<'a> {
    pub(super) shell: &'a Shell,
    pub(super) g: &'a Graph,
    pub(super) cx: Context<'a>,
    /// Faces at each vertex.
    pub(super) vertex_faces: Vec<Vec<usize>>,
    /// Active linear members (pillar, beam, brace) per vertex.
    pub(super) members_at: BTreeMap<u32, Vec<usize>>,
    /// The half width of the active linear member on an edge.
    pub(super) member_half: BTreeMap<usize, f32>,
    pub(super) edge_role: BTreeMap<usize, String>,
    /// The active edges (role not `null`) with their two ends, in edge order (`plane_members`).
    pub(super) active_edges: Vec<(usize, [DVec3; 2])>,
    pub(super) wall_material: String,
    pub(super) meshes: Vec<std::sync::Arc<Mesh>>,
    /// Each stored mesh's sharing key (a 128-bit hash of the operator's text key), and the mesh
    /// stored under each key.
    pub(super) keys: Vec<Option<u128>>,
    pub(super) mesh_keys: HashMap<u128, usize>,
    /// For [`Ctx::store_from`]: the earlier build's keyed meshes already stored in this one.
    reused: Vec<Option<usize>>,
    /// Union of the boxes tested for the slot being placed.
    pub(super) probe: Option<(Vec3, Vec3)>,
    /// Active edges at each vertex with their roles (for slot keys).
    pub(super) edges_at: BTreeMap<u32, Vec<usize>>,
    /// The build options as text, part of every slot key (written once per build).
    pub(super) opts_key: String,
}

impl Ctx<'_> {
    pub(super) fn store(&mut self, key: Option<String>, m: Mesh) -> usize {
        let key = key.map(|k| {
            let mut h = KeyHash::new();
            h.str(&k);
            h.finish()
        });
        self.store_shared(key, Arc::new(m))
    }

    fn store_shared(&mut self, key: Option<u128>, m: Arc<Mesh>) -> usize {
        if let Some(k) = key
            && let Some(&i) = self.mesh_keys.get(&k)
        {
            return i;
        }
        self.meshes.push(m);
        let i = self.meshes.len() - 1;
        if let Some(k) = key {
            self.mesh_keys.insert(k, i);
        }
        self.keys.push(key);
        i
    }

    /// The active edges (not `null`) lying on face `f`'s plane (both ends within 0.3 m of it).
    pub(super) fn plane_members(&self, f: usize) -> Vec<usize> {
        let fm = &self.g.faces[f];
        let near = |p: DVec3| (p - fm.origin).dot(fm.normal).abs() <= 0.3;
        self.active_edges.iter().filter(|(_, [a, b])| near(*a) && near(*b)).map(|(e, _)| *e).collect()
    }

    /// A mesh of an earlier build, stored as a fresh build would store it (each keyed mesh
    /// looked up once: `reused` maps the earlier build's index to this one's).
    fn store_from(&mut self, prev: &Building, m: usize) -> usize {
        if let Some(&Some(i)) = self.reused.get(m) {
            return i;
        }
        let key = prev.mesh_keys.get(m).copied().flatten();
        let keyed = key.is_some();
        let i = match key.and_then(|k| self.mesh_keys.get(&k)) {
            Some(&i) => i,
            None => self.store_shared(key, prev.meshes[m].clone()),
        };
        if keyed {
            if self.reused.len() < prev.meshes.len() {
                self.reused.resize(prev.meshes.len(), None);
            }
            self.reused[m] = Some(i);
        }
        i
    }

    /// Everything slot `s`'s placement reads besides the occupancy, as a 128-bit hash
    /// ([`KeyHash`], fed field by field: at 3,500 slots, building the same as text was a fifth
    /// of an incremental rebuild).
    fn slot_key(&self, s: &SlotAttributes, query_key: u128) -> u128 {
        let mut k = KeyHash::new();
        k.u64(s.kind as u64);
        k.u64(s.id as u64);
        k.str(&s.role);
        k.u64(s.prob.to_bits());
        match &s.asset {
            Some(a) => {
                k.u64(1);
                k.str(a);
            }
            None => k.u64(0),
        }
        k.u64(s.theta_i.len() as u64);
        for (name, v) in &s.theta_i {
            k.str(name);
            match v {
                ParamValue::Bool(b) => k.u64(u64::from(*b)),
                ParamValue::Int(i) => k.u64(0x100 ^ *i as u64),
                ParamValue::Number(x) => {
                    k.u64(0x200);
                    k.u64(x.to_bits());
                }
                ParamValue::IntList(l) => {
                    k.u64(0x300 ^ l.len() as u64);
                    l.iter().for_each(|i| k.u64(*i as u64));
                }
                ParamValue::Text(t) => {
                    k.u64(0x400);
                    k.str(t);
                }
            }
        }
        k.str(&self.opts_key);
        k.u64((query_key >> 64) as u64);
        k.u64(query_key as u64);
        let member = |k: &mut KeyHash, e: usize| {
            k.u64(e as u64);
            match self.edge_role.get(&e) {
                Some(r) => k.str(r),
                None => k.u64(u64::MAX),
            }
            k.u64(self.member_half.get(&e).map_or(u64::MAX, |h| u64::from(h.to_bits())));
        };
        match s.kind {
            SlotKind::Face => {
                if matches!(s.role.as_str(), "window" | "opening") {
                    k.str(&self.wall_material);
                    // Shutters keep clear of the members on the wall's plane.
                    k.u64(u64::MAX - 1);
                    for e in self.plane_members(s.id) {
                        member(&mut k, e);
                    }
                }
                k.u64(u64::MAX - 2);
                for &e in &self.shell.faces[s.id].edges {
                    member(&mut k, e as usize);
                }
            }
            SlotKind::Edge => {
                for v in self.shell.edges[s.id].v {
                    k.u64(u64::MAX - 3);
                    for &e in self.edges_at.get(&v).into_iter().flatten() {
                        member(&mut k, e);
                    }
                }
            }
        }
        k.finish()
    }

    /// A face's polygon as a mesh in the building frame.
    pub(super) fn surface_mesh(&self, f: usize, material: &str) -> Mesh {
        ring_mesh(&face_rings(self.shell, f), self.g.faces[f].normal, material)
    }

    pub(super) fn edge_hosts(&self, e: usize) -> BTreeSet<usize> {
        let edge = &self.shell.edges[e];
        let mut h: BTreeSet<usize> = edge.faces.iter().map(|&f| f as usize).collect();
        for v in edge.v {
            h.extend(self.vertex_faces[v as usize].iter().copied());
        }
        h
    }
}

pub(super) fn face_rings(shell: &Shell, f: usize) -> Vec<Vec<DVec3>> {
    shell.faces[f].rings.iter().map(|r| r.iter().map(|&v| shell.vertices[v as usize]).collect()).collect()
}

/// The triangles of a planar polygon with holes, in f32.
fn ring_triangles(rings: &[Vec<DVec3>], normal: DVec3) -> Vec<[Vec3; 3]> {
    let flat: Vec<DVec3> = rings.iter().flatten().copied().collect();
    crate::geom::triangulate(rings, normal).into_iter().map(|t| t.map(|i| v3(flat[i]))).collect()
}

pub(super) fn ring_mesh(rings: &[Vec<DVec3>], normal: DVec3, material: &str) -> Mesh {
    let mut m = Mesh::default();
    for t in ring_triangles(rings, normal) {
        m.tri(material, t);
    }
    m
}

/// Shell triangles with their face ids, in the building frame.
fn shell_triangles(shell: &Shell, g: &Graph) -> Vec<([Vec3; 3], usize)> {
    (0..shell.faces.len())
        .flat_map(|f| ring_triangles(&face_rings(shell, f), g.faces[f].normal).into_iter().map(move |t| (t, f)))
        .collect()
}

/// [`super::build_with`]: the slot loop, the shell's surfaces no slot built, the collision report.
pub(super) fn build_with(
    shell: &Shell,
    g: &Graph,
    attrs: &Attributes,
    cx: &Context,
    prev: Option<&Building>,
) -> Building {
    let Context { lib, roles, opts, .. } = *cx;
    // Its records hold meshes of its own level of detail.
    let prev = prev.filter(|p| p.detail == opts.detail);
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
                if matches!(s.theta_i.get("cross_section"), Some(ParamValue::Text(x)) if x == "circular") {
                    r * 1.35
                } else {
                    r / 2.0 * 1.35 * std::f64::consts::SQRT_2
                }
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
        .map(|(i, _)| (i, joint_score(cx, "empty_wall", &wall_theta, &[], &wall_query, i).score))
        .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
        .map(|(i, _)| i);
    let wall_material = wall_asset.map(|i| lib.assets[i].material("surface")).unwrap_or_else(|| "plaster_lime".into());
    let wall_material = crate::colour::tinted(&wall_material, colour(&wall_theta, "colour"));
    let mut ctx = Ctx {
        shell,
        g,
        cx: *cx,
        vertex_faces,
        members_at,
        member_half,
        active_edges: edge_role
            .iter()
            .filter(|(_, r)| r.as_str() != "null")
            .map(|(&e, _)| (e, shell.edges[e].v.map(|v| shell.vertices[v as usize])))
            .collect(),
        edge_role,
        wall_material,
        meshes: Vec::new(),
        keys: Vec::new(),
        mesh_keys: HashMap::new(),
        reused: Vec::new(),
        probe: None,
        edges_at,
        opts_key: format!("{opts:?}"),
    };
    let mut queries: BTreeMap<String, Query> = BTreeMap::new();
    for s in &attrs.slots {
        queries.entry(s.role.clone()).or_insert_with(|| role_query(lib, attrs, &s.role));
    }
    // The role's text as part of each slot's key (exact bits).
    let query_keys: BTreeMap<&String, u128> = queries
        .iter()
        .map(|(r, q)| {
            let mut h = KeyHash::new();
            h.str(&q.key());
            (r, h.finish())
        })
        .collect();
    timings.insert("prepare".to_string(), t0.elapsed().as_secs_f64() * 1e3);

    // Retrieval and placement, in the paper's order.
    let t1 = Instant::now();
    let mut t_retrieve = 0.0;
    // The shell's triangles and their BVH: the earlier build's (it was built on this shell).
    let mut world = match prev.and_then(|p| p.shell_world.clone()) {
        Some(part) => World::on(part),
        None => World::new(shell_triangles(shell, g)),
    };
    let mut pin_diags = Vec::new();
    for s in &attrs.slots {
        if let (Some(pin), false) = (&s.asset, lib.for_role(&s.role).any(|(_, a)| s.asset.as_ref() == Some(&a.id))) {
            let serves = lib.get(pin).map(|a| a.roles.join(", ")).unwrap_or_else(|| "no role".into());
            pin_diags.push(Diagnostic {
                code: "asset-role-mismatch",
                severity: "warning",
                slot: Some(slot_label(s.kind, s.id)),
                message: format!(
                    "{} is a {} slot but the pinned asset '{pin}' serves {serves}: the role's default is used",
                    slot_label(s.kind, s.id),
                    s.role
                ),
            });
        }
    }
    let mut b = Building {
        meshes: Vec::new(),
        components: Vec::new(),
        slots: Vec::new(),
        diagnostics: pin_diags,
        ncr: 1.0,
        colliding: Vec::new(),
        timings_ms: BTreeMap::new(),
        origin: shell.origin,
        detail: opts.detail,
        mesh_keys: Vec::new(),
        records: BTreeMap::new(),
        shell_world: Some(world.shell_part()),
        recomputed: 0,
        reused: 0,
    };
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
    let mut ranker = Ranker::default();
    // Per placed component, a fingerprint of its name and boxes (for `seen`).
    let mut fps: Vec<u64> = Vec::new();
    for i in order {
        // A batch's watchdog stops a building that runs past its time here.
        crate::fault::checkpoint();
        let s = &attrs.slots[i];
        if rank(s) == 5 {
            continue;
        }
        let slot_key = ctx.slot_key(s, query_keys[&s.role]);
        // Reuse: same key, and the same components around the region its candidates were tested in.
        if let Some(rec) = prev.and_then(|p| p.records.get(&(s.kind, s.id)))
            && rec.recorded.key == slot_key
            && seen(&world, &fps, rec.recorded.probe) == rec.recorded.seen
        {
            let p = prev.expect("a record comes from prev");
            let r = &rec.recorded;
            match (&r.outcome, rec.component) {
                (&Ok(fp), Some(ci)) => {
                    // Shares its θ, boxes and hosts; only the mesh indices are this build's.
                    let mut c = p.components[ci].clone();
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
                    fps.push(fp);
                    b.components.push(c);
                    b.records.insert((s.kind, s.id), SlotRecord { recorded: r.clone(), component: Some(idx) });
                }
                (outcome, _) => {
                    if let Err(d) = outcome {
                        b.diagnostics.push(d.clone());
                    }
                    b.records.insert((s.kind, s.id), rec.clone());
                }
            }
            b.slots.push(r.report.clone());
            b.reused += 1;
            continue;
        }
        b.recomputed += 1;
        ctx.probe = None;
        let tr = Instant::now();
        let d_i = slot_dims(&ctx, s);
        let cands = ranker.candidates(&ctx.cx, s, &d_i, &queries[&s.role]);
        t_retrieve += tr.elapsed().as_secs_f64() * 1e3;
        // Each candidate with whether it is the role's fallback.
        let mut tried: Vec<(Ranked, bool)> = cands.into_iter().map(|c| (c, false)).collect();
        if opts.constraints {
            if let Some(d) = lib.default_for(&s.role) {
                tried.push((ranker.scored(&ctx.cx, s, &d_i, &queries[&s.role], d), true));
            }
        } else {
            tried.truncate(1);
        }
        let mut last_fail = Failure::Empty;
        let mut done = false;
        for ((ai, sc, theta_ia), is_fallback) in tried {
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
                    let report = SlotReport {
                        id: s.id,
                        kind: s.kind,
                        role: s.role.clone(),
                        asset: Some(asset.id.clone()),
                        score: Some(crate::geom::round6(sc.score)),
                        state,
                    };
                    let fp = fingerprint(&c);
                    b.records.insert(
                        (s.kind, s.id),
                        SlotRecord {
                            recorded: Arc::new(Recorded {
                                key: slot_key,
                                probe: ctx.probe,
                                seen: seen_now,
                                report: report.clone(),
                                outcome: Ok(fp),
                            }),
                            component: Some(idx),
                        },
                    );
                    b.slots.push(report);
                    if s.kind == SlotKind::Face {
                        built_faces.insert(s.id);
                    }
                    fps.push(fp);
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
                Failure::Collides(h) => (
                    "collision",
                    format!("{label} ({}): every candidate collides with {}", s.role, describe_hits(h, &b.components)),
                ),
                Failure::Floating(why) => ("floating-component", format!("{label} ({}): {why}", s.role)),
                Failure::DoesNotFit(why) => ("infeasible-slot", format!("{label} ({}): {why}", s.role)),
                Failure::Empty => {
                    ("infeasible-slot", format!("{label} ({}): no asset in the library serves this role", s.role))
                }
            };
            let d = Diagnostic { code, severity: "warning", slot: Some(label), message };
            let report = SlotReport {
                id: s.id,
                kind: s.kind,
                role: s.role.clone(),
                asset: None,
                score: None,
                state: State::Infeasible,
            };
            b.records.insert(
                (s.kind, s.id),
                SlotRecord {
                    recorded: Arc::new(Recorded {
                        key: slot_key,
                        probe: ctx.probe,
                        seen: seen(&world, &fps, ctx.probe),
                        report: report.clone(),
                        outcome: Err(d.clone()),
                    }),
                    component: None,
                },
            );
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
        let instances = vec![Instance { mesh, rot: Quat::IDENTITY, t: Vec3::ZERO }];
        b.components.push(Component::unslotted(
            format!("face_{f:03}_shell"),
            f,
            "shell",
            instances,
            Default::default(),
            BTreeSet::new(),
        ));
    }
    // The chimneys the roofs' θ asks for, steps up to raised doors (above low), then (at a high
    // level of detail) the surfaces' trim: ridge caps, gutters, verge boards, plinths, cornices,
    // which yield to both.
    super::chimney::add(&mut ctx, &mut world, &mut b);
    if opts.detail != super::Detail::Low {
        super::door_steps::add(&mut ctx, &mut world, &mut b);
    }
    if opts.detail == super::Detail::High {
        super::surface_trim::add(&mut ctx, &mut world, &mut b);
    }
    timings.insert("place".to_string(), t1.elapsed().as_secs_f64() * 1e3);

    // The collision report: every placed component against the shell and every other one. Under
    // the constraints the placement world already holds every placed component's boxes, each
    // under its index (the shell's surfaces have none); without them it holds none yet.
    let t2 = Instant::now();
    let mut check = world;
    if !opts.constraints {
        for (i, c) in b.components.iter().enumerate() {
            check.occupy(&c.boxes, i);
        }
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
                b.diagnostics.push(Diagnostic {
                    code: "collision",
                    severity: "warning",
                    slot: Some(slot_label(c.kind, c.slot)),
                    message: format!("{} collides with {}", c.name, describe_hits(&hits, &b.components)),
                });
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
    for b in c.boxes.iter() {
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

pub(super) fn describe_hits(h: &BTreeSet<Hit>, comps: &[Component]) -> String {
    // Faces by id, then components by name (not by index, which depends on what was placed before).
    let mut comp_names: Vec<String> = h
        .iter()
        .filter_map(|x| {
            if let Hit::Component(c) = x {
                Some(comps.get(*c).map_or_else(|| format!("component {c}"), |c| c.name.clone()))
            } else {
                None
            }
        })
        .collect();
    comp_names.sort();
    let names: Vec<String> = h
        .iter()
        .filter_map(|x| if let Hit::Face(f) = x { Some(format!("face {f}")) } else { None })
        .chain(comp_names)
        .take(4)
        .collect();
    let more = h.len().saturating_sub(4);
    if more > 0 { format!("{} and {more} more", names.join(", ")) } else { names.join(", ") }
}

pub(super) enum Failure {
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
        theta: Arc::new(theta.clone()),
        fallback: false,
        instances: Vec::new(),
        surround: None,
        boxes: Default::default(),
        hosts: Default::default(),
    }
}

/// A colour parameter's value in θ (`none` when θ has none).
pub(super) fn colour<'t>(theta: &'t BTreeMap<String, ParamValue>, name: &str) -> &'t str {
    match theta.get(name) {
        Some(ParamValue::Text(c)) => c,
        _ => crate::colour::NONE,
    }
}

/// A mesh's sharing key: everything its generator reads (sizes by their exact bits).
pub(super) fn key(asset: &Asset, theta: &BTreeMap<String, ParamValue>, dims: &[f32]) -> String {
    let d: Vec<String> = dims.iter().map(|x| format!("{:x}", x.to_bits())).collect();
    format!("{}|{}|{}", asset.id, d.join(","), serde_json::to_string(theta).unwrap_or_default())
}

/// θ with the sizes `names` slimmer, for further tries where the first collides: 60% of each,
/// then 36%, for an asset other than the role's fallback the closest to that its catalog offers
/// (`Support::closest`: a range's least at most), so a stone member is tried slimmer in stone
/// before another asset is tried at all. Never larger than θ, and without the sizes θ already had.
pub(super) fn slimmer_thetas(
    asset: &Asset,
    names: &[&str],
    theta: &BTreeMap<String, ParamValue>,
    fallback: bool,
) -> Vec<BTreeMap<String, ParamValue>> {
    let mut out: Vec<BTreeMap<String, ParamValue>> = Vec::new();
    for k in [0.6, 0.36] {
        let mut t = theta.clone();
        for &name in names {
            let Some(ParamValue::Number(x)) = theta.get(name) else { continue };
            let want = ParamValue::Number(x * k);
            let offered = match asset.params.get(name) {
                _ if fallback => x * k,
                Some(support) => crate::params::num(Some(&support.closest(&want))).unwrap_or(*x),
                None if asset.is_procedural() => x * k,
                None => *x,
            };
            t.insert(name.into(), ParamValue::Number(crate::geom::round6(offered.min(*x))));
        }
        if t != *theta && out.last() != Some(&t) {
            out.push(t);
        }
    }
    out
}

/// The frame rotation taking local x, y, z to the given world axes (orthonormal, right-handed).
pub(super) fn frame(x: DVec3, y: DVec3, z: DVec3) -> Quat {
    Quat::from_mat3(&Mat3::from_cols(v3(x), v3(y), v3(z))).normalize()
}

/// What an operator made for a slot, before it is tested: its parts (a mesh's sharing key, the
/// mesh in the component's frame, its translation), one rotation for all, and the faces it may
/// touch (its host, the faces at an edge's ends, a pillar's support).
pub(super) struct Candidate {
    pub(super) parts: Vec<(Option<String>, Mesh, Vec3)>,
    pub(super) rot: Quat,
    pub(super) hosts: BTreeSet<usize>,
}

/// The last step of every operator: the parts' boxes moved into place and, under the
/// constraints, tested against the occupancy; then the meshes stored (shared by key) and the
/// component made.
pub(super) fn commit(
    ctx: &mut Ctx,
    world: &World,
    s: &SlotAttributes,
    theta: &BTreeMap<String, ParamValue>,
    Candidate { parts, rot, hosts }: Candidate,
) -> Result<Component, Failure> {
    let boxes: Vec<Obb> =
        parts.iter().flat_map(|(_, m, t)| m.boxes.iter().map(move |b| b.transformed(rot, *t))).collect();
    if ctx.cx.opts.constraints {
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
    let paint = colour(theta, "colour");
    let lib = ctx.cx.lib;
    let masonry = |name: &str| lib.materials.get(name).is_some_and(|x| x.masonry);
    // Stone, brick and concrete keep their own colour beside parts that take paint (a red door's
    // stone surround); a component all of masonry is painted as asked.
    let all_masonry = parts.iter().flat_map(|(_, m, _)| m.tris.keys()).all(|n| masonry(n));
    for (k, mut m, t) in parts {
        // The role's colour on every part but glass, the wall's own reveals and masonry beside
        // paintable parts (the key holds θ).
        let wall = ctx.wall_material.as_str();
        m.tint(paint, |name| {
            name == wall || lib.materials.get(name).is_some_and(|x| x.alpha < 1.0 || (!all_masonry && x.masonry))
        });
        let mesh = ctx.store(k, m);
        c.instances.push(Instance { mesh, rot, t });
    }
    c.boxes = boxes.into();
    c.hosts = Arc::new(hosts);
    Ok(c)
}

fn place(
    ctx: &mut Ctx,
    world: &World,
    s: &SlotAttributes,
    asset: &Asset,
    theta: &BTreeMap<String, ParamValue>,
    fallback: bool,
) -> Result<Component, Failure> {
    match (s.kind, s.role.as_str()) {
        (SlotKind::Face, "window" | "opening") => inset_attach(ctx, world, s, asset, theta, fallback),
        (SlotKind::Face, _) => surface_replace(ctx, world, s, asset, theta),
        (SlotKind::Edge, "pillar") => support_attach(ctx, world, s, asset, theta, fallback),
        (SlotKind::Edge, "railing") => repeat_along(ctx, world, s, asset, theta),
        (SlotKind::Edge, _) => edge_attach(ctx, world, s, asset, theta, fallback),
    }
}

pub(super) fn to_geo(ring: &[DVec2]) -> LineString<f64> {
    LineString::from(ring.iter().map(|p| Coord { x: p.x, y: p.y }).collect::<Vec<_>>())
}

/// A polygon for geo's predicates (`contains` runs its relate): the rings as line strings, the
/// holes without area left out (they take nothing away); `None` when the outer ring has no area.
/// On such rings relate says its results are undefined, and a real shell has them (a sliver
/// face, a collapsed hole): a slot without area holds nothing.
pub(super) fn solid_polygon(rings: &[Vec<DVec2>]) -> Option<geo::Polygon<f64>> {
    use geo::Winding;
    // geo's winding order is `None` on an open ring as well as on one without area, so each ring
    // is closed first (as `Polygon::new` would close it).
    let closed = |r: &[DVec2]| {
        let mut l = to_geo(r);
        l.close();
        l
    };
    let (outer, holes) = rings.split_first()?;
    let outer = closed(outer);
    outer.winding_order()?;
    let holes = holes.iter().map(|r| closed(r)).filter(|h| h.winding_order().is_some()).collect();
    Some(geo::Polygon::new(outer, holes))
}

pub(super) fn v3(p: DVec3) -> Vec3 {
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

/// A 128-bit key: the fields' bytes gathered, then one XXH3-128 (deterministic, no seed from
/// the run; the records it keys live only in memory): equal inputs, equal keys; different inputs
/// collide with odds of about 2⁻¹²⁸ per pair. Strings carry their length, so no two sequences of
/// fields give the same bytes.
pub(super) struct KeyHash(Vec<u8>);

impl KeyHash {
    pub(super) fn new() -> KeyHash {
        KeyHash(Vec::with_capacity(512))
    }

    pub(super) fn u64(&mut self, x: u64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }

    pub(super) fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.0.extend_from_slice(s.as_bytes());
    }

    pub(super) fn finish(&self) -> u128 {
        xxhash_rust::xxh3::xxh3_128(&self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slot_polygon_has_area_unless_its_outer_ring_is_flat() {
        // Shell rings come open (the last point is not the first again).
        let rect = vec![DVec2::new(0.0, 0.0), DVec2::new(2.0, 0.0), DVec2::new(2.0, 1.0), DVec2::new(0.0, 1.0)];
        let flat_hole = vec![DVec2::new(0.5, 0.5), DVec2::new(1.0, 0.5), DVec2::new(1.5, 0.5)];
        let hole = vec![DVec2::new(0.5, 0.25), DVec2::new(1.0, 0.25), DVec2::new(1.0, 0.75)];
        let p = solid_polygon(&[rect.clone(), flat_hole, hole]).expect("a rectangle has area");
        assert_eq!(p.interiors().len(), 1, "the hole without area is left out, the other kept");
        let sliver = vec![DVec2::new(0.0, 0.0), DVec2::new(1.0, 0.0), DVec2::new(2.0, 0.0)];
        assert!(solid_polygon(&[sliver]).is_none());
    }
}

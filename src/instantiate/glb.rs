//! The GLB writer (gltf-json + `gltf::binary::Glb`): building → one group per role → one named
//! node per component (`face_042_window`) with `extras` saying what made it; repeated assets share
//! one glTF mesh; one PBR material per material name; flat-shaded triangles with normals. The
//! root node turns the building's Z-up local frame into glTF's Y-up and moves it back to where
//! the input shell was (its exact f64 origin is also in the root's extras). Pure: returns bytes.

use std::collections::BTreeMap;

use gltf::json;
use json::validation::Checked::Valid;
use json::validation::USize64;
use json::{Index, accessor, buffer, material, mesh as jmesh, scene};
use serde_json::json as j;

use super::{Building, Component};
use crate::geom::round6;
use crate::library::Library;

struct Writer {
    root: json::Root,
    bin: Vec<u8>,
    materials: BTreeMap<String, Index<json::Material>>,
}

/// Extras as written, without a parse back (`RawValue::from_string` checks what we just wrote).
fn extras<T: serde::Serialize>(v: &T) -> json::Extras {
    serde_json::value::to_raw_value(v).ok()
}

impl Writer {
    /// A VEC3 float accessor over `data`, written straight into the binary chunk.
    fn vec3_accessor(&mut self, data: impl Iterator<Item = [f32; 3]>, bounds: bool) -> Index<json::Accessor> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let off = self.bin.len();
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        let mut count = 0usize;
        for p in data {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
                self.bin.extend_from_slice(&p[k].to_le_bytes());
            }
            count += 1;
        }
        let view = self.root.push(buffer::View {
            buffer: Index::new(0),
            byte_length: USize64::from(self.bin.len() - off),
            byte_offset: Some(USize64::from(off)),
            byte_stride: None,
            name: None,
            target: Some(Valid(buffer::Target::ArrayBuffer)),
            extensions: None,
            extras: None,
        });
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Valid(accessor::GenericComponentType(accessor::ComponentType::F32)),
            extensions: None,
            extras: None,
            type_: Valid(accessor::Type::Vec3),
            min: bounds.then(|| j!(lo)),
            max: bounds.then(|| j!(hi)),
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    fn material(&mut self, name: &str, lib: &Library) -> Index<json::Material> {
        if let Some(i) = self.materials.get(name) {
            return *i;
        }
        // A tinted name (`brick_red~8b3a2e`): the library material in the colour asked for
        // (sRGB hex → glTF's linear factors).
        let (base, tint) = crate::colour::split_tint(name);
        let mut m = lib.materials.get(base).copied().unwrap_or(crate::library::Material {
            color: [0.7; 3],
            alpha: 1.0,
            metallic: 0.0,
            roughness: 0.8,
            masonry: false,
        });
        if let Some(t) = tint {
            m.color = crate::colour::linear(t);
        }
        let c = m.color.map(|x| x as f32);
        let blend = m.alpha < 1.0;
        let idx = self.root.push(json::Material {
            alpha_cutoff: None,
            alpha_mode: Valid(if blend { material::AlphaMode::Blend } else { material::AlphaMode::Opaque }),
            double_sided: blend,
            name: Some(name.to_string()),
            pbr_metallic_roughness: material::PbrMetallicRoughness {
                base_color_factor: material::PbrBaseColorFactor([c[0], c[1], c[2], m.alpha as f32]),
                metallic_factor: material::StrengthFactor(m.metallic as f32),
                roughness_factor: material::StrengthFactor(m.roughness as f32),
                ..Default::default()
            },
            ..Default::default()
        });
        self.materials.insert(name.to_string(), idx);
        idx
    }

    fn mesh(&mut self, m: &crate::library::mesh::Mesh, name: String, lib: &Library) -> Option<Index<json::Mesh>> {
        let mut prims = Vec::new();
        for (mat, tris) in &m.tris {
            if tris.is_empty() {
                continue;
            }
            let pa = self.vec3_accessor(tris.iter().flatten().map(|p| p.to_array()), true);
            let normals = tris.iter().flat_map(|t| {
                let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize_or(glam::Vec3::Z).to_array();
                [n, n, n]
            });
            let na = self.vec3_accessor(normals, false);
            let material = self.material(mat, lib);
            prims.push(jmesh::Primitive {
                attributes: BTreeMap::from([
                    (Valid(jmesh::Semantic::Positions), pa),
                    (Valid(jmesh::Semantic::Normals), na),
                ]),
                extensions: None,
                extras: None,
                indices: None,
                material: Some(material),
                mode: Valid(jmesh::Mode::Triangles),
                targets: None,
            });
        }
        if prims.is_empty() {
            return None;
        }
        Some(self.root.push(json::Mesh {
            extensions: None,
            extras: None,
            name: Some(name),
            primitives: prims,
            weights: None,
        }))
    }

    fn node(
        &mut self,
        name: String,
        mesh: Option<Index<json::Mesh>>,
        (rot, t): Pose,
        ex: json::Extras,
        children: Vec<Index<scene::Node>>,
    ) -> Index<scene::Node> {
        self.root.push(scene::Node {
            name: Some(name),
            mesh,
            rotation: rot.map(scene::UnitQuaternion),
            translation: t,
            extras: ex,
            children: (!children.is_empty()).then_some(children),
            ..Default::default()
        })
    }
}

/// A node's rotation (unit quaternion, x y z w) and translation, each left out when identity.
type Pose = (Option<[f32; 4]>, Option<[f32; 3]>);

/// What made a component, in its node's extras (serialised straight, in this field order).
#[derive(serde::Serialize)]
struct ComponentExtras<'a> {
    slot: usize,
    kind: crate::recipe::SlotKind,
    role: &'a str,
    role_prob: f64,
    asset: &'a str,
    score: f64,
    phi_text: f64,
    phi_geom: f64,
    phi_param: f64,
    theta_i: &'a BTreeMap<String, crate::params::ParamValue>,
    fallback: bool,
    state: &'a str,
}

fn component_extras<'a>(c: &'a Component, state: &'a str) -> ComponentExtras<'a> {
    ComponentExtras {
        slot: c.slot,
        kind: c.kind,
        role: &c.role,
        role_prob: round6(c.prob),
        asset: &c.asset,
        score: round6(c.scored.score),
        phi_text: round6(c.scored.phi_text),
        phi_geom: round6(c.scored.phi_geom),
        phi_param: round6(c.scored.phi_param),
        theta_i: &c.theta,
        fallback: c.fallback,
        state,
    }
}

fn trs(rot: glam::Quat, t: glam::Vec3) -> Pose {
    let r = (rot.angle_between(glam::Quat::IDENTITY) > 1e-6).then(|| rot.normalize().to_array());
    let t = (t.length() > 0.0).then(|| t.to_array());
    (r, t)
}

/// The GLB bytes of a building.
pub fn write(b: &Building, lib: &Library, name: &str) -> Vec<u8> {
    // Positions and normals, 24 bytes a triangle corner each (one allocation, not a doubling).
    let corners: usize = b.meshes.iter().flat_map(|m| m.tris.values().map(|t| 3 * t.len())).sum();
    let bin = Vec::with_capacity(24 * corners + 8 * b.meshes.len());
    let mut w = Writer { root: json::Root::default(), bin, materials: BTreeMap::new() };
    w.root.asset.generator = Some(format!("proxybuild {}", env!("CARGO_PKG_VERSION")));
    let mut gl_mesh: BTreeMap<usize, Option<Index<json::Mesh>>> = BTreeMap::new();
    let mut groups: BTreeMap<String, Vec<Index<scene::Node>>> = BTreeMap::new();
    for c in &b.components {
        let mut children = Vec::new();
        let mut own_mesh = None;
        let (mut rot, mut t) = (None, None);
        let single = c.instances.len() == 1;
        for (k, inst) in c.instances.iter().enumerate() {
            let gm = match gl_mesh.get(&inst.mesh) {
                Some(m) => *m,
                None => {
                    let m = w.mesh(
                        &b.meshes[inst.mesh],
                        format!("{}_{}", if c.asset.is_empty() { "shell" } else { &c.asset }, inst.mesh),
                        lib,
                    );
                    gl_mesh.insert(inst.mesh, m);
                    m
                }
            };
            let (r, tr) = trs(inst.rot, inst.t);
            if single {
                own_mesh = gm;
                rot = r;
                t = tr;
            } else {
                children.push(w.node(format!("{}_unit_{k:02}", c.name), gm, (r, tr), None, vec![]));
            }
        }
        if let Some(sm) = c.surround {
            let gm = w.mesh(&b.meshes[sm], format!("{}_wall", c.name), lib);
            // The surround is in the building frame: undo the component's own transform.
            let inv = if single { c.instances[0].rot.inverse() } else { glam::Quat::IDENTITY };
            let tt = if single { -(inv * c.instances[0].t) } else { glam::Vec3::ZERO };
            children.push(w.node(
                format!("{}_wall", c.name),
                gm,
                trs(inv, tt),
                extras(&j!({"role": "empty_wall", "cut_for": c.name})),
                vec![],
            ));
        }
        // Components exist only for placed slots (an infeasible one leaves its face to `shell`).
        let state = match (c.role.as_str(), c.fallback) {
            ("shell", _) => "kept",
            (_, true) => "fallback",
            _ => "placed",
        };
        let ex = if c.role == "shell" {
            extras(&j!({"slot": c.slot, "kind": c.kind, "role": "shell", "state": state}))
        } else {
            extras(&component_extras(c, state))
        };
        let n = w.node(c.name.clone(), own_mesh, (rot, t), ex, children);
        groups.entry(c.role.clone()).or_default().push(n);
    }
    let mut top = Vec::new();
    for (role, nodes) in groups {
        top.push(w.node(role.clone(), None, (None, None), extras(&j!({"role": role, "count": nodes.len()})), nodes));
    }
    // Z-up → Y-up: −90° about X; then back to the input's place (glTF is Y-up: (x, z, −y)).
    let s = std::f32::consts::FRAC_1_SQRT_2;
    let o = b.origin;
    let t = [o.x as f32, o.z as f32, -o.y as f32];
    let root_extras = extras(&j!({
        "generator": "proxybuild",
        "origin": [o.x, o.y, o.z],
        "up": "the building is modelled Z-up in metres; this node turns it Y-up",
        "ncr": round6(b.ncr),
        "diagnostics": b.diagnostics.len(),
    }));
    let root =
        w.node(name.to_string(), None, (Some([-s, 0.0, 0.0, s]), (t != [0.0; 3]).then_some(t)), root_extras, top);
    while !w.bin.len().is_multiple_of(4) {
        w.bin.push(0);
    }
    w.root.push(json::Buffer {
        byte_length: USize64::from(w.bin.len()),
        name: None,
        uri: None,
        extensions: None,
        extras: None,
    });
    let sc =
        w.root.push(json::Scene { extensions: None, extras: None, name: Some(name.to_string()), nodes: vec![root] });
    w.root.scene = Some(sc);
    let mut js = json::serialize::to_vec(&w.root).unwrap_or_default();
    while !js.len().is_multiple_of(4) {
        js.push(b' ');
    }
    let bin = std::mem::take(&mut w.bin);
    gltf::binary::Glb {
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
        json: js.into(),
        bin: Some(bin.into()),
    }
    .to_vec()
    .unwrap_or_default()
}

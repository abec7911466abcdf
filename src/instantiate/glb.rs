//! The GLB writer (gltf-json + `gltf::binary::Glb`): building → one group per role → one named
//! node per component (`face_042_window`) with `extras` saying what made it; repeated assets share
//! one glTF mesh; one PBR material per material name, a textured one with its baked maps
//! embedded (`super::texture`); flat-shaded triangles with normals, and texture coordinates in
//! metres and tangents where the material is textured. The root node turns the building's Z-up local frame into glTF's Y-up and moves it back to where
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
    /// Each material once, with the metres a tile of its texture covers where it has one.
    materials: BTreeMap<String, (Index<json::Material>, Option<[f64; 2]>)>,
    /// Bake and embed procedural textures (`--no-textures`: flat colours only).
    textures: bool,
    sampler: Option<Index<json::texture::Sampler>>,
    budget: Budget,
}

/// What a GLB costs a viewer: the triangles it stores (each shared mesh once) and draws (every
/// instance), its meshes and nodes, and its textures (baked maps, their PNG bytes).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Budget {
    pub triangles_drawn: usize,
    pub triangles_stored: usize,
    pub meshes: usize,
    pub nodes: usize,
    pub textures: usize,
    pub texture_bytes: usize,
    pub bytes: usize,
}

/// Extras as written, without a parse back (`RawValue::from_string` checks what we just wrote).
fn extras<T: serde::Serialize>(v: &T) -> json::Extras {
    serde_json::value::to_raw_value(v).ok()
}

impl Writer {
    /// A float accessor of `N` components (VEC2, VEC3 or VEC4) over `data`, written straight into
    /// the binary chunk; with `bounds`, its min and max (positions need them).
    fn float_accessor<const N: usize>(
        &mut self,
        data: impl Iterator<Item = [f32; N]>,
        bounds: bool,
    ) -> Index<json::Accessor> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let off = self.bin.len();
        let (mut lo, mut hi) = ([f32::MAX; N], [f32::MIN; N]);
        let mut count = 0usize;
        for p in data {
            for k in 0..N {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
                self.bin.extend_from_slice(&p[k].to_le_bytes());
            }
            count += 1;
        }
        let view = self.view(off, Some(buffer::Target::ArrayBuffer));
        let type_ = match N {
            2 => accessor::Type::Vec2,
            3 => accessor::Type::Vec3,
            _ => accessor::Type::Vec4,
        };
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Valid(accessor::GenericComponentType(accessor::ComponentType::F32)),
            extensions: None,
            extras: None,
            type_: Valid(type_),
            min: bounds.then(|| j!(lo.to_vec())),
            max: bounds.then(|| j!(hi.to_vec())),
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    /// A buffer view over the binary chunk from `off` to its end (written 4-byte aligned).
    fn view(&mut self, off: usize, target: Option<buffer::Target>) -> Index<buffer::View> {
        self.root.push(buffer::View {
            buffer: Index::new(0),
            byte_length: USize64::from(self.bin.len() - off),
            byte_offset: Some(USize64::from(off)),
            byte_stride: None,
            name: None,
            target: target.map(Valid),
            extensions: None,
            extras: None,
        })
    }

    /// A PNG embedded in the binary chunk, as a texture repeating over its surfaces.
    fn texture(&mut self, png: &[u8], name: String) -> Index<json::Texture> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let off = self.bin.len();
        self.bin.extend_from_slice(png);
        self.budget.textures += 1;
        self.budget.texture_bytes += png.len();
        let view = self.view(off, None);
        let image = self.root.push(json::Image {
            buffer_view: Some(view),
            mime_type: Some(json::image::MimeType("image/png".into())),
            name: Some(name.clone()),
            uri: None,
            extensions: None,
            extras: None,
        });
        let sampler = *self.sampler.get_or_insert_with(|| {
            self.root.push(json::texture::Sampler {
                mag_filter: Some(Valid(json::texture::MagFilter::Linear)),
                min_filter: Some(Valid(json::texture::MinFilter::LinearMipmapLinear)),
                name: None,
                wrap_s: Valid(json::texture::WrappingMode::Repeat),
                wrap_t: Valid(json::texture::WrappingMode::Repeat),
                extensions: None,
                extras: None,
            })
        });
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        self.root.push(json::Texture {
            name: Some(name),
            sampler: Some(sampler),
            source: image,
            extensions: None,
            extras: None,
        })
    }

    fn material(&mut self, name: &str, lib: &Library) -> (Index<json::Material>, Option<[f64; 2]>) {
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
            pattern: None,
        });
        if let Some(t) = tint {
            m.color = crate::colour::linear(t);
        }
        let c = m.color.map(|x| x as f32);
        let blend = m.alpha < 1.0;
        // A textured material: its colour, roughness and metalness are in the maps (factors 1).
        let baked = m.pattern.filter(|_| self.textures && !blend).map(|p| (super::texture::baked(name, &m, p), p));
        let info = |index| json::texture::Info { index, tex_coord: 0, extensions: None, extras: None };
        let (pbr, normal, tile) = match &baked {
            Some((t, p)) => {
                let base = self.texture(&t.base_color, format!("{name}_base_color"));
                let mr = self.texture(&t.metallic_roughness, format!("{name}_metallic_roughness"));
                let normal = self.texture(&t.normal, format!("{name}_normal"));
                (
                    material::PbrMetallicRoughness {
                        base_color_factor: material::PbrBaseColorFactor([1.0, 1.0, 1.0, m.alpha as f32]),
                        base_color_texture: Some(info(base)),
                        metallic_factor: material::StrengthFactor(1.0),
                        roughness_factor: material::StrengthFactor(1.0),
                        metallic_roughness_texture: Some(info(mr)),
                        ..Default::default()
                    },
                    Some(material::NormalTexture {
                        index: normal,
                        scale: 1.0,
                        tex_coord: 0,
                        extensions: None,
                        extras: None,
                    }),
                    Some(super::texture::tile_m(*p)),
                )
            }
            None => (
                material::PbrMetallicRoughness {
                    base_color_factor: material::PbrBaseColorFactor([c[0], c[1], c[2], m.alpha as f32]),
                    metallic_factor: material::StrengthFactor(m.metallic as f32),
                    roughness_factor: material::StrengthFactor(m.roughness as f32),
                    ..Default::default()
                },
                None,
                None,
            ),
        };
        let idx = self.root.push(json::Material {
            alpha_cutoff: None,
            alpha_mode: Valid(if blend { material::AlphaMode::Blend } else { material::AlphaMode::Opaque }),
            double_sided: blend,
            name: Some(name.to_string()),
            pbr_metallic_roughness: pbr,
            normal_texture: normal,
            // The pattern and the metres one repeat of its maps covers, for tools that re-texture.
            // and the linear colour its base colour map was baked from (the factor is white).
            extras: tile.and_then(|t| {
                extras(&j!({"texture": m.pattern, "tile_m": t, "base_color": m.color.map(|c| (c * 1e4).round() / 1e4)}))
            }),
            ..Default::default()
        });
        self.materials.insert(name.to_string(), (idx, tile));
        (idx, tile)
    }

    fn mesh(&mut self, m: &crate::library::mesh::Mesh, name: String, lib: &Library) -> Option<Index<json::Mesh>> {
        let mut prims = Vec::new();
        for (mat, tris) in &m.tris {
            if tris.is_empty() {
                continue;
            }
            let pa = self.float_accessor(tris.iter().flatten().map(|p| p.to_array()), true);
            let normals = tris.iter().flat_map(|t| {
                let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize_or(glam::Vec3::Z).to_array();
                [n, n, n]
            });
            let na = self.float_accessor(normals, false);
            let (material, tile) = self.material(mat, lib);
            let mut attributes =
                BTreeMap::from([(Valid(jmesh::Semantic::Positions), pa), (Valid(jmesh::Semantic::Normals), na)]);
            if let Some(tile) = tile {
                let frames: Vec<SurfaceFrame> = tris.iter().map(SurfaceFrame::of).collect();
                let uv = tris.iter().zip(&frames).flat_map(|(t, f)| t.map(|p| f.uv(p, tile)));
                let ta = self.float_accessor(uv, false);
                let tangents = frames.iter().flat_map(|f| [f.tangent(); 3]);
                let tg = self.float_accessor(tangents, false);
                attributes.insert(Valid(jmesh::Semantic::TexCoords(0)), ta);
                attributes.insert(Valid(jmesh::Semantic::Tangents), tg);
            }
            prims.push(jmesh::Primitive {
                attributes,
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
        self.budget.meshes += 1;
        self.budget.triangles_stored += m.triangle_count();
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

/// A triangle's texture frame: `u` across the surface, level (to the right seen from outside),
/// `v` up it (up a wall, up a roof's slope); on a level face `u` is +X and `v` +Y. Texture
/// coordinates are metres along them over the tile's size, `v` turned down as glTF's runs, so a
/// brick is a brick's size whatever the face and the images stand upright on walls.
struct SurfaceFrame {
    u: glam::Vec3,
    v: glam::Vec3,
}

impl SurfaceFrame {
    fn of(t: &[glam::Vec3; 3]) -> SurfaceFrame {
        let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize_or(glam::Vec3::Z);
        let level = glam::Vec3::new(n.x, n.y, 0.0);
        let u = if level.length() > 1e-3 { glam::Vec3::Z.cross(level).normalize() } else { glam::Vec3::X };
        SurfaceFrame { u, v: n.cross(u).normalize_or(glam::Vec3::Y) }
    }

    fn uv(&self, p: glam::Vec3, [tw, th]: [f64; 2]) -> [f32; 2] {
        [p.dot(self.u) / tw as f32, -p.dot(self.v) / th as f32]
    }

    /// glTF's TANGENT: `u`, and +1 where the bitangent (normal × tangent) is `v`, as built.
    fn tangent(&self) -> [f32; 4] {
        [self.u.x, self.u.y, self.u.z, 1.0]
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
/// With `textures`, textured materials carry their baked maps and their meshes texture
/// coordinates and tangents.
pub fn write(b: &Building, lib: &Library, name: &str, textures: bool) -> Vec<u8> {
    write_counted(b, lib, name, textures).0
}

/// [`write`], with what the file costs.
pub fn write_counted(b: &Building, lib: &Library, name: &str, textures: bool) -> (Vec<u8>, Budget) {
    // Positions and normals, 24 bytes a triangle corner each (one allocation, not a doubling).
    let corners: usize = b.meshes.iter().flat_map(|m| m.tris.values().map(|t| 3 * t.len())).sum();
    let bin = Vec::with_capacity(24 * corners + 8 * b.meshes.len());
    let mut w = Writer {
        root: json::Root::default(),
        bin,
        materials: BTreeMap::new(),
        textures,
        sampler: None,
        budget: Budget { triangles_drawn: b.triangle_count(), ..Default::default() },
    };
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
    let bytes = gltf::binary::Glb {
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
        json: js.into(),
        bin: Some(bin.into()),
    }
    .to_vec()
    .unwrap_or_default();
    let budget = Budget { nodes: w.root.nodes.len(), bytes: bytes.len(), ..w.budget };
    (bytes, budget)
}

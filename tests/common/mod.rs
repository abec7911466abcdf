//! Helpers shared by the end-to-end tests: the shared fixtures, running the binary, and a tiny
//! GLB writer for loader tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// `../shared/data` beside the project (or `PROXYBUILD_SHARED_DATA`). The fixtures are required:
/// a missing folder fails the test rather than skipping it.
pub fn shared_data() -> PathBuf {
    let dir = std::env::var_os("PROXYBUILD_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data"));
    assert!(
        dir.join("cityjson").is_dir(),
        "shared fixtures not found at {} (set PROXYBUILD_SHARED_DATA)",
        dir.display()
    );
    dir
}

pub fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_proxybuild")).args(args).output().expect("run proxybuild")
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Run `inspect --json` and parse the report; panics with stderr if it failed.
pub fn inspect_json(path: &Path, extra: &[&str]) -> serde_json::Value {
    let p = path.to_string_lossy();
    let mut args = vec!["inspect", p.as_ref(), "--json"];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "inspect {} failed: {}", path.display(), stderr(&o));
    serde_json::from_slice(&o.stdout).expect("inspect --json prints JSON")
}

/// One node of a test GLB: its name, translation and triangles (position triples, Y-up).
pub type GlbNode<'a> = (&'a str, [f32; 3], Vec<[[f32; 3]; 3]>);

/// A GLB with one mesh per node.
pub fn write_glb(path: &Path, nodes: &[GlbNode]) {
    use gltf::json;
    use json::validation::Checked::Valid;
    use json::validation::USize64;
    let mut root = json::Root::default();
    let mut bin: Vec<u8> = Vec::new();
    let buffer = json::Index::new(0);
    let mut scene_nodes = Vec::new();
    for (name, t, tris) in nodes {
        let pts: Vec<[f32; 3]> = tris.iter().flatten().copied().collect();
        let mut min = [f32::INFINITY; 3];
        let mut max = [f32::NEG_INFINITY; 3];
        for p in &pts {
            for k in 0..3 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
        }
        let offset = bin.len();
        for p in &pts {
            for c in p {
                bin.extend_from_slice(&c.to_le_bytes());
            }
        }
        let view = root.push(json::buffer::View {
            buffer,
            byte_length: USize64::from(pts.len() * 12),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: Some(Valid(json::buffer::Target::ArrayBuffer)),
            extensions: None,
            extras: Default::default(),
        });
        let acc = root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(pts.len()),
            component_type: Valid(json::accessor::GenericComponentType(json::accessor::ComponentType::F32)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(json::accessor::Type::Vec3),
            min: Some(json::Value::from(min.to_vec())),
            max: Some(json::Value::from(max.to_vec())),
            name: None,
            normalized: false,
            sparse: None,
        });
        let mut attributes = std::collections::BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), acc);
        let mesh = root.push(json::Mesh {
            extensions: None,
            extras: Default::default(),
            name: None,
            primitives: vec![json::mesh::Primitive {
                attributes,
                extensions: None,
                extras: Default::default(),
                indices: None,
                material: None,
                mode: Valid(json::mesh::Mode::Triangles),
                targets: None,
            }],
            weights: None,
        });
        scene_nodes.push(root.push(json::Node {
            mesh: Some(mesh),
            name: Some(name.to_string()),
            translation: Some(*t),
            ..Default::default()
        }));
    }
    root.push(json::Buffer {
        byte_length: USize64::from(bin.len()),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    let scene = root.push(json::Scene { extensions: None, extras: Default::default(), name: None, nodes: scene_nodes });
    root.scene = Some(scene);
    let mut js = json::serialize::to_vec(&root).unwrap();
    while js.len() % 4 != 0 {
        js.push(b' ');
    }
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
        json: js.into(),
        bin: Some(bin.into()),
    };
    std::fs::write(path, glb.to_vec().unwrap()).unwrap();
}

/// Triangles of an axis-aligned box in glTF's Y-up frame, two per side, outward winding.
pub fn box_triangles(size: [f32; 3]) -> Vec<[[f32; 3]; 3]> {
    let [x, y, z] = size;
    let c = |i: usize| {
        [if i & 1 != 0 { x } else { 0.0 }, if i & 2 != 0 { y } else { 0.0 }, if i & 4 != 0 { z } else { 0.0 }]
    };
    // Quads (outward, counter-clockwise seen from outside) on corner ids (bit0 x, bit1 y, bit2 z).
    let quads = [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];
    let mut t = Vec::new();
    for q in quads {
        t.push([c(q[0]), c(q[1]), c(q[2])]);
        t.push([c(q[0]), c(q[2]), c(q[3])]);
    }
    t
}

//! Bad input gives a clear error naming the file (and line or object), exit code 2, no panic.

mod common;

use common::*;
use std::path::Path;

/// Write `content` to `name` in a temp dir, run inspect, expect exit 2 and `needles` in stderr.
fn expect_error(name: &str, content: &[u8], needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join(name);
    std::fs::write(&f, content).unwrap();
    expect_error_at(&f, needles);
}

fn expect_error_at(f: &Path, needles: &[&str]) {
    let o = run(&["inspect", f.to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{}: {err}", f.display());
    assert!(!err.contains("panicked"), "{err}");
    assert!(o.stdout.is_empty(), "nothing on stdout on failure");
    assert!(err.contains(&f.display().to_string()), "error names the file: {err}");
    for n in needles {
        assert!(err.contains(n), "expected '{n}' in: {err}");
    }
}

const CUBE_HEAD: &str =
    r#"{"type":"CityJSON","version":"2.0","transform":{"scale":[0.001,0.001,0.001],"translate":[0,0,0]},"#;

#[test]
fn truncated_files() {
    let full = std::fs::read(shared_data().join("cityjson/3dbag_b2.city.json")).unwrap();
    expect_error("cut.city.json", &full[..full.len() / 2], &["cut.city.json:1:", "ends early"]);
    let seq = std::fs::read(shared_data().join("cityjson/3dbag_b2.city.jsonl")).unwrap();
    expect_error("cut.city.jsonl", &seq[..seq.len() - 200], &["cut.city.jsonl:3:", "ends early"]);
    let mut glb = Vec::new();
    let dir = tempfile::tempdir().unwrap();
    write_glb(&dir.path().join("b.glb"), &[("b", [0.0; 3], box_triangles([1.0, 1.0, 1.0]))]);
    glb.extend(std::fs::read(dir.path().join("b.glb")).unwrap());
    expect_error("cut.glb", &glb[..glb.len() - 40], &["malformed glTF"]);
    expect_error("cut.obj", b"v 0 0 0\nv 1 0 0\nv 1 1", &["cut.obj:3:", "vertex needs 3 coordinates"]);
}

#[test]
fn malformed_files() {
    expect_error("bad.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 two 3\n", &["bad.obj:4:", "'two' is not a vertex index"]);
    expect_error(
        "bad.city.json",
        br#"{"type":"CityJSON","version":"2.0","CityObjects":[]}"#,
        &["no 'CityObjects' object"],
    );
    expect_error(
        "bad2.city.json",
        br#"{"type":"Feature","CityObjects":{}}"#,
        &["type is 'Feature', expected 'CityJSON'"],
    );
    let geom = format!(
        r#"{CUBE_HEAD}"vertices":[[0,0,0],[1000,0,0],[0,1000,0]],"CityObjects":{{"b1":{{"type":"Building","geometry":[{{"type":"Solid","lod":"2","boundaries":[[0,1,2]]}}]}}}}}}"#
    );
    expect_error("nest.city.json", geom.as_bytes(), &["object 'b1'", "surface 0 is not an array of rings"]);
    expect_error("bad.glb", b"glTF\x02\x00\x00\x00garbage", &["malformed glTF"]);
}

#[test]
fn unknown_format_and_empty_files() {
    expect_error("shell.stl", b"solid x\nfacet normal 0 0 1\n", &["unknown shell format"]);
    expect_error("empty.obj", b"", &["file is empty"]);
    expect_error("blank.city.json", b"   \n\n", &["file is empty"]);
    let o = run(&["inspect", "/nonexistent/shell.obj"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("/nonexistent/shell.obj: cannot read file"), "{}", stderr(&o));
}

#[test]
fn non_finite_coordinates() {
    expect_error("nan.obj", b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", &["nan.obj:2:", "not a finite number"]);
    expect_error("inf.obj", b"v 0 0 0\nv 1 0 0\nv 0 1e400 0\nf 1 2 3\n", &["inf.obj:3:", "not a finite number"]);
    // JSON has no NaN literal; a huge number overflows to infinity after the transform.
    let cj = r#"{"type":"CityJSON","version":"2.0","transform":{"scale":[1e308,1,1],"translate":[0,0,0]},"vertices":[[0,0,0],[10,0,0],[0,1,0]],"CityObjects":{"b":{"type":"Building","geometry":[{"type":"MultiSurface","lod":"2","boundaries":[[[0,1,2]]]}]}}}"#.to_string();
    expect_error("inf.city.json", cj.as_bytes(), &["not a finite number"]);
}

#[test]
fn indices_out_of_range() {
    expect_error(
        "idx.obj",
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n",
        &["idx.obj:4:", "index 4 is out of range (3 vertices defined so far)"],
    );
    expect_error("neg.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n", &["neg.obj:4:", "index -4 is out of range"]);
    let cj = format!(
        r#"{CUBE_HEAD}"vertices":[[0,0,0],[1000,0,0],[0,1000,0]],"CityObjects":{{"b1":{{"type":"Building","geometry":[{{"type":"MultiSurface","lod":"2","boundaries":[[[0,1,7]]]}}]}}}}}}"#
    );
    expect_error("idx.city.json", cj.as_bytes(), &["object 'b1'", "index 7 is out of range (3 vertices)"]);
}

#[test]
fn shells_with_no_faces() {
    expect_error("verts.obj", b"v 0 0 0\nv 1 0 0\n", &["no faces"]);
    // All faces degenerate after welding.
    expect_error(
        "degen.obj",
        b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n",
        &["no faces left after dropping 1 degenerate face(s)"],
    );
    let cj = format!(r#"{CUBE_HEAD}"vertices":[],"CityObjects":{{"b1":{{"type":"Building","geometry":[]}}}}}}"#);
    expect_error("none.city.json", cj.as_bytes(), &["no CityObject has 3D geometry"]);
    let f = shared_data().join("cityjson/3dbag_b2.city.json");
    let o = run(&["inspect", f.to_str().unwrap(), "--lod", "3.3"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no CityObject has 3D geometry at LoD 3.3"), "{}", stderr(&o));
}

#[test]
fn shells_over_the_limits() {
    // One face with more vertices than a ring may hold (docs/limits.md).
    let mut s = String::from("v 0 0 0\nv 1 0 0\nv 0 1 0\nf");
    for _ in 0..100_001 {
        s.push_str(" 1");
    }
    s.push('\n');
    expect_error(
        "huge.obj",
        s.as_bytes(),
        &["huge.obj:4:", "too large: vertices in one face is 100001, the limit is 100000"],
    );
}

/// Coordinates no building has (a wrong transform or unit): refused, the object named, instead
/// of a shell 10³¹ m wide.
#[test]
fn coordinates_beyond_any_building() {
    expect_error(
        "far.obj",
        b"v 0 0 0\nv 1 0 0\nv 0 1e10 0\nf 1 2 3\n",
        &["far.obj", "coordinates out of range", "1.000e10 from the origin"],
    );
    // A CityJSON transform scaled 1e6 too far: a 1,000 km house.
    let cj = r#"{"type":"CityJSON","version":"2.0","transform":{"scale":[1000,1000,1000],"translate":[0,0,0]},
        "vertices":[[0,0,0],[1000,0,0],[0,1000,0],[0,0,1000]],
        "CityObjects":{"b1":{"type":"Building","geometry":[{"type":"MultiSurface","lod":"2","boundaries":[[[0,2,1]],[[0,1,3]],[[0,3,2]],[[1,2,3]]]}]}}}"#;
    expect_error("wide.city.json", cj.as_bytes(), &["object 'b1'", "1000000 m across", "10000 m limit"]);
}

#[test]
fn bad_usage_exits_2() {
    let o = run(&["inspect"]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&["inspect", "x.obj", "--weld", "0.5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("must be in [0, 0.1)"), "{}", stderr(&o));
    let o = run(&["frobnicate"]);
    assert_eq!(o.status.code(), Some(2));
}

/// A one-triangle glTF whose primitive says `prim` and whose accessors are `accessors` (JSON),
/// its buffer a `data:` URI of three float positions and three u16 indices.
fn gltf_with(prim: &str, accessors: &str) -> String {
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{prim}]}}],
"buffers":[{{"byteLength":44,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAABAAIAAAA="}}],
"bufferViews":[{{"buffer":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":6}}],
"accessors":{accessors}}}"#
    )
}

/// The same document as a GLB (JSON chunk only; its buffer stays a `data:` URI).
fn glb_of(json: &str) -> Vec<u8> {
    let mut js = json.as_bytes().to_vec();
    js.resize(js.len().div_ceil(4) * 4, b' ');
    let mut out = b"glTF".to_vec();
    out.extend(2u32.to_le_bytes());
    out.extend((12 + 8 + js.len() as u32).to_le_bytes());
    out.extend((js.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(js);
    out
}

#[test]
fn gltf_primitives_that_name_missing_or_wrong_accessors() {
    // Both made the `gltf` crate panic (found by the `shell` fuzz target, docs/limits.md).
    const POS: &str = r#"{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}"#;
    const IDX: &str = r#"{"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}"#;
    let good = gltf_with(r#"{"attributes":{"POSITION":0},"indices":1}"#, &format!("[{POS},{IDX}]"));
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("good.gltf"), &good).unwrap();
    let o = run(&["inspect", dir.path().join("good.gltf").to_str().unwrap()]);
    assert!(o.status.success(), "the well-formed triangle reads: {}", stderr(&o));
    // POSITION names an accessor the file does not have (the validation indexed it unchecked).
    let missing = gltf_with(r#"{"attributes":{"POSITION":0},"indices":1}"#, "[]");
    expect_error("missing.gltf", missing.as_bytes(), &["malformed glTF", "POSITION", "accessor 0 of 0"]);
    expect_error("missing.glb", &glb_of(&missing), &["malformed glTF", "accessor 0 of 0"]);
    // The indices name the float position accessor (the index reader hit `unreachable!`).
    let floats = gltf_with(r#"{"attributes":{"POSITION":0},"indices":0}"#, &format!("[{POS},{IDX}]"));
    expect_error("floats.gltf", floats.as_bytes(), &["malformed glTF", "not of unsigned integer scalars"]);
    expect_error("floats.glb", &glb_of(&floats), &["malformed glTF", "not of unsigned integer scalars"]);
    // Positions of another type, none at all, or a stride shorter than a position (the crate's
    // element reader asserted the size and sliced short elements).
    let prim = r#"{"attributes":{"POSITION":0},"indices":1}"#;
    let shorts = gltf_with(prim, &format!("[{},{IDX}]", POS.replace("5126", "5123")));
    expect_error("shorts.gltf", shorts.as_bytes(), &["malformed glTF", "POSITION accessor 0 is not of float VEC3"]);
    let empty = gltf_with(prim, &format!("[{},{IDX}]", POS.replace(r#""count":3"#, r#""count":0"#)));
    expect_error("empty.gltf", empty.as_bytes(), &["malformed glTF", "has no elements"]);
    let strided = good.replace(r#"{"buffer":0,"byteLength":36}"#, r#"{"buffer":0,"byteLength":36,"byteStride":4}"#);
    expect_error("strided.gltf", strided.as_bytes(), &["malformed glTF", "byte stride of 4 < 12"]);
    // A GLB header whose length is shorter than the header itself (the crate subtracted).
    let mut short = glb_of(&good);
    short[8..12].copy_from_slice(&4u32.to_le_bytes());
    expect_error("short.glb", &short, &["malformed glTF", "shorter than the 12-byte header"]);
}

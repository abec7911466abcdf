//! End-to-end: the CityGML reader on the real fixtures in `../shared/data/citygml` (1.0, 2.0 and
//! 3.0), counted against counts made independently of it, and its errors.
//!
//! The expected counts come from the fixtures' README and from Python's `xml.etree`, counting
//! `gml:Polygon` elements by the innermost thematic surface above them and leaving out what is
//! under `interiorRoom`, `interiorFurniture` and `interiorBuildingInstallation`:
//!
//! ```python
//! import xml.etree.ElementTree as ET, collections
//! tag = lambda e: e.tag.split('}')[1]
//! SURF = {'WallSurface','RoofSurface','GroundSurface','Window','Door','WindowSurface','DoorSurface'}
//! def count(e, inb=False, label=None, c=None):
//!     c = collections.Counter() if c is None else c
//!     t = tag(e)
//!     if t in ('interiorRoom', 'interiorFurniture', 'interiorBuildingInstallation'): return c
//!     inb = inb or t == 'Building'
//!     label = t.replace('Surface', '') if t in ('WindowSurface', 'DoorSurface') else (t if t in SURF else label)
//!     if t == 'Polygon' and inb: c[label] += 1; return c
//!     for ch in e: count(ch, inb, label, c)
//!     return c
//! print(count(ET.parse(FILE).getroot()))
//! ```

mod common;

use std::collections::BTreeMap;

use common::*;
use serde_json::Value;

/// Faces per label over every shell of an `inspect --json` report (merged triangles counted).
fn labels(report: &Value) -> BTreeMap<String, u64> {
    let mut out = BTreeMap::new();
    for s in report["shells"].as_array().unwrap() {
        for f in s["faces"].as_array().unwrap() {
            let l = f["source"]["label"].as_str().unwrap_or("none").to_string();
            *out.entry(l).or_default() += 1;
        }
    }
    out
}

fn expect(pairs: &[(&str, u64)]) -> BTreeMap<String, u64> {
    pairs.iter().map(|(k, v)| (k.to_string(), *v)).collect()
}

/// A fixture, its building count and its faces per label.
type Case<'a> = (&'a str, usize, &'a [(&'a str, u64)]);

#[test]
fn the_citygml_fixtures_read_with_their_polygons_and_labels() {
    let dir = shared_data().join("citygml");
    let cases: [Case; 5] = [
        // CityGML 3.0 LoD2: 4 walls, a gable roof, a ground.
        ("fzk_haus_lod2_citygml3.gml", 1, &[("GroundSurface", 1), ("RoofSurface", 2), ("WallSurface", 4)]),
        // CityGML 3.0 LoD3: 210 polygons; 11 windows and 2 doors as filling surfaces in the walls'
        // holes; the lod3Solid's references to the CompositeSurfaces are not counted twice.
        (
            "fzk_haus_lod3_citygml3.gml",
            1,
            &[("Door", 2), ("GroundSurface", 1), ("RoofSurface", 4), ("WallSurface", 192), ("Window", 11)],
        ),
        // CityGML 1.0: 111 buildings, 1,056 polygons (`lod2Solid` + `boundedBy`).
        (
            "munich_lod2_4424_5482_citygml1.gml",
            111,
            &[("GroundSurface", 111), ("RoofSurface", 217), ("WallSurface", 728)],
        ),
        // CityGML 2.0 LoD4: the outer shell only (the room's surfaces and furniture are left out;
        // the room's openings refer to the same window and door polygons).
        (
            "sig3d_simple_building_lod4_citygml2.gml",
            1,
            &[("Door", 1), ("GroundSurface", 1), ("RoofSurface", 4), ("WallSurface", 16), ("Window", 2)],
        ),
        ("tum_main_entrance_lod2_citygml3.gml", 1, &[("GroundSurface", 1), ("RoofSurface", 2), ("WallSurface", 14)]),
    ];
    for (file, shells, want) in cases {
        let r = inspect_json(&dir.join(file), &[]);
        assert_eq!(r["shells"].as_array().unwrap().len(), shells, "{file}");
        assert_eq!(labels(&r), expect(want), "{file}");
        for s in r["shells"].as_array().unwrap() {
            assert_eq!(s["counts"]["dropped_faces"], 0, "{file}: {}", s["object"]);
            // Every face names the line of its polygon.
            assert!(s["faces"].as_array().unwrap().iter().all(|f| f["source"]["line"].as_u64().unwrap_or(0) > 0));
        }
    }
}

#[test]
fn buildings_are_picked_by_gml_id_and_lod() {
    let f = shared_data().join("citygml/munich_lod2_4424_5482_citygml1.gml");
    let all = inspect_json(&f, &[]);
    let first = all["shells"][0]["object"].as_str().unwrap().to_string();
    let one = inspect_json(&f, &["--object", &first]);
    assert_eq!(one["shells"].as_array().unwrap().len(), 1);
    assert_eq!(one["shells"][0]["object"], first.as_str());
    let o = run(&["inspect", f.to_str().unwrap(), "--object", "no-such-building"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no object 'no-such-building'"), "{}", stderr(&o));
    // The LoD3 house read at LoD2 (none there): a clear error.
    let lod3 = shared_data().join("citygml/fzk_haus_lod3_citygml3.gml");
    let o = run(&["inspect", lod3.to_str().unwrap(), "--lod", "2"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// `eval` scores real CityGML openings: window and door recall beside the rule baseline.
#[test]
fn eval_scores_the_openings_of_citygml_files() {
    let f = shared_data().join("citygml/fzk_haus_lod3_citygml3.gml");
    let o = run(&["eval", "--json", "--data", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["model"]["openings"]["Window"]["faces"], 11);
    assert_eq!(r["model"]["openings"]["Door"]["faces"], 2);
    assert_eq!(r["baseline"]["openings"]["Window"]["faces"], 11);
}

#[test]
fn bad_citygml_names_the_line_and_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let head = r#"<?xml version="1.0"?>
<core:CityModel xmlns:core="http://www.opengis.net/citygml/2.0" xmlns:bldg="http://www.opengis.net/citygml/building/2.0" xmlns:gml="http://www.opengis.net/gml">
<core:cityObjectMember><bldg:Building gml:id="b"><bldg:lod2MultiSurface><gml:MultiSurface><gml:surfaceMember>
"#;
    let tail = "</gml:surfaceMember></gml:MultiSurface></bldg:lod2MultiSurface></bldg:Building></core:cityObjectMember></core:CityModel>\n";
    let ring = |list: &str| {
        format!(
            "<gml:Polygon><gml:exterior><gml:LinearRing><gml:posList>{list}</gml:posList></gml:LinearRing></gml:exterior></gml:Polygon>\n"
        )
    };
    let cases = [
        ("number.gml", ring("0 0 0 1 0 0 1 one 0 0 0 0"), "'one'"),
        ("short.gml", ring("0 0 0 1 0 0 0 0 0"), "at least 3"),
        ("xml.gml", "<gml:Polygon></gml:LinearRing>\n".to_string(), "malformed XML"),
    ];
    for (name, body, msg) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, format!("{head}{body}{tail}")).unwrap();
        let o = run(&["inspect", p.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{name}");
        let e = stderr(&o);
        assert!(e.contains(&format!("{name}:4:")) && e.contains(msg), "{name}: {e}");
        assert!(!e.contains("panicked"), "{e}");
    }
    // Sniffed by content: a CityGML document under another extension.
    let p = dir.path().join("house.xml");
    std::fs::write(&p, format!("{head}{}{tail}", ring("0 0 0 1 0 0 1 1 0 0 1 0 0 0 0"))).unwrap();
    let r = inspect_json(&p, &[]);
    assert_eq!(r["shells"][0]["object"], "b");
}

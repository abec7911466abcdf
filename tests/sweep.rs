//! Issue 40: every building of every shared fixture builds in `batch`, in many styles, at every
//! level of detail, without a panic or a timeout, and the report lists them all. `.ci/run` runs
//! this bounded part of `proxybuild bench --sweep`: every building at low in ten styles, and at
//! medium and high in every third of them (the whole sweep: `bench --sweep`, docs/limits.md).

mod common;

use common::*;
use serde_json::Value;

#[test]
fn every_fixture_building_builds_in_ten_styles_at_every_level() {
    let data = shared_data();
    let dirs: Vec<String> =
        ["cityjson", "citygml", "obj"].iter().map(|d| data.join(d).to_str().unwrap().to_string()).collect();
    let mut args = vec!["bench", "--json", "--sweep"];
    args.extend(dirs.iter().map(String::as_str));
    args.extend(["--sweep-styles", "10", "--sweep-sample", "3", "--timeout", "120"]);
    let o = run(&args);
    assert!(o.status.success(), "a panic or a timeout: {}\n{}", stdout(&o), stderr(&o));
    let r: Value = serde_json::from_str(&stdout(&o)).unwrap();
    let cells = r["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 10 + 4 + 4, "ten styles at low, four at medium and high");
    // Every input's buildings, the same count in every cell, and each one built.
    let buildings = cells[0]["buildings"].as_u64().unwrap();
    assert!(buildings >= 300, "every building of the fixtures: {buildings}");
    for c in cells {
        assert_eq!(c["buildings"], buildings, "{c}");
        assert_eq!(c["panics"], 0, "{c}");
        assert_eq!(c["timed_out"], 0, "{c}");
        assert_eq!(c["ok"], buildings, "every building builds: {c}");
        assert!(c["ncr"].as_f64().unwrap() > 0.99, "{c}");
        // Nearly every slot holds its asset: the few left out are real conflicts (a downpipe
        // every candidate of which meets a window), not a whole role lost.
        let (slots, infeasible) = (c["slots"].as_u64().unwrap(), c["infeasible"].as_u64().unwrap());
        assert!(infeasible * 100 <= slots, "more than 1% of the slots infeasible: {c}");
    }
    for level in ["low", "medium", "high"] {
        assert!(cells.iter().any(|c| c["detail"] == level), "{level}");
    }
}

//! Issue 40: a panic is our bug, never the user's problem, and no building stops a city. With the
//! test-only trigger `PROXYBUILD_TEST_FAULT` a build panics (`panic:ID`), hangs passing its
//! checkpoints (`hang:ID`) or hangs without ever passing one (`spin:ID`), and each command that
//! builds shows its behaviour: `build` one line and exit 1, `batch` the building reported and the
//! rest built (a watchdog for hangs), `watch` an `internal-error` and it keeps watching with the
//! last good output. (`lsp`: `tests/lsp.rs`.) Also: a building at the coordinates of a projected
//! CRS whose eastings carry their zone (EPSG:3879) reads without loss.

mod common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::*;
use serde_json::Value;

/// The binary with a test fault, and without `RUST_BACKTRACE` (a user's default).
fn faulty(fault: &str, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_proxybuild"))
        .args(args)
        .env("PROXYBUILD_TEST_FAULT", fault)
        .env_remove("RUST_BACKTRACE")
        .output()
        .unwrap()
}

fn report(dir: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(dir.join("report.jsonl")).unwrap();
    text.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

/// The ten buildings of the 3D BAG sample with several levels of detail, and their ids.
fn ten_buildings() -> (std::path::PathBuf, Vec<String>) {
    let city = shared_data().join("cityjson/3dbag_multi_lod_10buildings.city.json");
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&city).unwrap()).unwrap();
    let ids = v["CityObjects"]
        .as_object()
        .unwrap()
        .iter()
        .filter(|(_, o)| o["type"] == "Building")
        .map(|(k, _)| k.clone())
        .collect();
    (city, ids)
}

#[test]
fn build_reports_an_internal_error_in_one_line_and_exits_1() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("house.glb");
    let recipe = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/timber_house.proxy");
    let o = faulty("panic:*", &["build", recipe.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "one line, no backtrace: {err}");
    assert!(lines[0].starts_with("error[internal-error]: test fault: a panic on purpose"), "{err}");
    assert!(lines[0].contains("(src/fault.rs:"), "where it happened: {err}");
    assert!(
        lines[0].ends_with("(this is a bug in proxybuild: please report it with the recipe and the shell)"),
        "{err}"
    );
    assert!(!out.exists(), "nothing written");
}

#[test]
fn batch_reports_a_panicking_building_and_builds_the_others() {
    let tmp = tempfile::tempdir().unwrap();
    let (city, ids) = ten_buildings();
    let out = tmp.path().join("out");
    let args =
        ["batch", city.to_str().unwrap(), "--out", out.to_str().unwrap(), "--style", "a dutch house", "--jobs", "2"];
    let o = faulty(&format!("panic:{}", ids[1]), &args);
    assert_eq!(o.status.code(), Some(1), "one failed: exit 1; {}", stderr(&o));
    let r = report(&out);
    assert_eq!(r.len(), ids.len(), "every building has its line: {r:?}");
    let failed: Vec<&Value> = r.iter().filter(|l| l["state"] != "ok").collect();
    assert_eq!(failed.len(), 1, "{failed:?}");
    assert_eq!(failed[0]["id"], ids[1].as_str());
    assert_eq!(failed[0]["state"], "failed");
    let e = failed[0]["error"].as_str().unwrap();
    assert!(e.starts_with("internal error: test fault: a panic on purpose") && e.contains("(src/fault.rs:"), "{e}");
    assert!(
        stdout(&o).contains(&format!("{} buildings: {} ok, 1 failed, 0 timed out", ids.len(), ids.len() - 1)),
        "{}",
        stdout(&o)
    );

    // --resume keeps the failed building's line as it was; --retry-failed builds it again.
    let o = faulty("none:x", &[&args[..], &["--resume"]].concat());
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let again = report(&out);
    assert_eq!(again.iter().filter(|l| l["state"] == "skipped").count(), ids.len() - 1);
    let kept: Vec<&Value> = again.iter().filter(|l| l["state"] == "failed").collect();
    assert_eq!(kept.len(), 1);
    assert_eq!(kept[0], failed[0], "the last run's line, as it was");
    let o = faulty("none:x", &[&args[..], &["--resume", "--retry-failed"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let retried = report(&out);
    let line = retried.iter().find(|l| l["id"] == ids[1].as_str()).unwrap();
    assert_eq!(line["state"], "ok", "{line}");
    assert!(Path::new(line["output"].as_str().unwrap()).is_file());
}

/// A supervisor that lags behind its workers (a loaded machine) hears a finished worker's last
/// line before it looks at whether the worker ended: every building is `ok`, none "stopped".
#[test]
fn a_lagging_supervisor_reports_every_finished_building_as_built() {
    let tmp = tempfile::tempdir().unwrap();
    let (city, ids) = ten_buildings();
    let out = tmp.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_proxybuild"))
        .args(["batch", city.to_str().unwrap(), "--out", out.to_str().unwrap(), "--style", "a dutch house"])
        .args(["--jobs", "2", "--detail", "low"])
        .env("PROXYBUILD_TEST_SUPERVISOR_LAG_MS", "250")
        .env_remove("RUST_BACKTRACE")
        .output()
        .unwrap();
    let r = report(&out);
    assert!(o.status.success(), "{}\n{r:?}", stderr(&o));
    assert_eq!(r.len(), ids.len());
    assert!(r.iter().all(|l| l["state"] == "ok"), "{r:?}");
}

/// A building that never ends is reported `timed_out` after `--building-timeout`, whether it
/// passes its checkpoints (stopped there) or not (left behind; a fresh worker takes its place),
/// and the batch finishes with every line.
#[test]
fn batch_goes_on_past_a_building_that_hangs() {
    let (city, ids) = ten_buildings();
    for how in ["hang", "spin"] {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        let t = Instant::now();
        let o = faulty(
            &format!("{how}:{}", ids[2]),
            &[
                "batch",
                city.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--style",
                "a dutch house",
                "--jobs",
                "2",
                "--building-timeout",
                "2",
            ],
        );
        assert_eq!(o.status.code(), Some(1), "{how}: {}", stderr(&o));
        assert!(t.elapsed() < Duration::from_secs(100), "{how}: the batch did not wait for it");
        let r = report(&out);
        assert_eq!(r.len(), ids.len(), "{how}: every line: {r:?}");
        let late: Vec<&Value> = r.iter().filter(|l| l["state"] == "timed_out").collect();
        assert_eq!(late.len(), 1, "{how}: {r:?}");
        assert_eq!(late[0]["id"], ids[2].as_str());
        assert!(late[0]["error"].as_str().unwrap().contains("--building-timeout"), "{}", late[0]);
        assert_eq!(r.iter().filter(|l| l["state"] == "ok").count(), ids.len() - 1, "{how}: the others built");
        assert!(stdout(&o).contains("1 timed out"), "{}", stdout(&o));
    }
}

/// `watch` on a recipe whose build panics: the `internal-error` is printed, the last good GLB is
/// left as it was, and it goes on watching (a later change is rebuilt, and reported again).
#[test]
fn watch_keeps_watching_after_an_internal_error() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::copy(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/house.obj"), dir.join("boom.obj")).unwrap();
    let recipe = dir.join("r.proxy");
    std::fs::write(&recipe, "shell \"boom.obj\"\nstyle \"a modern house\"\noutput \"r.glb\"\n").unwrap();
    let glb = dir.join("r.glb");
    std::fs::write(&glb, b"the last good output").unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_proxybuild"))
        .args(["watch", recipe.to_str().unwrap()])
        .env("PROXYBUILD_TEST_FAULT", "panic:boom.obj")
        .env_remove("RUST_BACKTRACE")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let stdout = child.stdout.take().unwrap();
    std::thread::spawn(move || {
        for l in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(l);
        }
    });
    let until = |want: &str| {
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut got = Vec::new();
        while let Ok(l) = rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
            let done = l.contains(want);
            got.push(l);
            if done {
                return got;
            }
        }
        panic!("no line with {want:?}: {got:?}");
    };
    let first = until("watching");
    assert!(first.iter().any(|l| l.contains("error[internal-error]") && l.contains("test fault")), "{first:?}");
    assert!(first.iter().any(|l| l.contains("not built") && l.contains("keeps the last good build")), "{first:?}");
    std::thread::sleep(Duration::from_millis(300));
    std::fs::write(&recipe, "shell \"boom.obj\"\nstyle \"a gothic house\"\noutput \"r.glb\"\n").unwrap();
    let second = until("not built");
    assert!(second.iter().any(|l| l.contains("error[internal-error]")), "{second:?}");
    assert!(child.try_wait().unwrap().is_none(), "still watching");
    assert_eq!(std::fs::read(&glb).unwrap(), b"the last good output");
    let _ = child.kill();
    let _ = child.wait();
}

/// EPSG:3879 (Finland, GK25) puts eastings at 25.5 million metres, since its zone number leads
/// them: such a building reads, and its shell is the same, to the micrometre, as the one at
/// the origin; the CityJSON written for it keeps its place.
#[test]
fn a_building_at_zone_prefixed_coordinates_reads_without_loss() {
    let tmp = tempfile::tempdir().unwrap();
    let city = |x0: f64, y0: f64| {
        format!(
            r#"{{"type":"CityJSON","version":"2.0","transform":{{"scale":[0.001,0.001,0.001],"translate":[{x0},{y0},12.5]}},
            "metadata":{{"referenceSystem":"https://www.opengis.net/def/crs/EPSG/0/3879"}},
            "vertices":[[0,0,0],[10000,0,0],[10000,8123,0],[0,8123,0],[0,0,6001],[10000,0,6001],[10000,8123,6001],[0,8123,6001],[5000,0,9307],[5000,8123,9307]],
            "CityObjects":{{"b":{{"type":"Building","geometry":[{{"type":"MultiSurface","lod":"2","boundaries":[
            [[0,3,2,1]],[[0,1,5,8,4]],[[2,3,7,9,6]],[[1,2,6,5]],[[3,0,4,7]],[[4,8,9,7]],[[5,6,9,8]]]}}]}}}}}}"#
        )
    };
    let far = tmp.path().join("helsinki.city.json");
    std::fs::write(&far, city(25_496_123.456, 6_672_987.654)).unwrap();
    let near = tmp.path().join("origin.city.json");
    std::fs::write(&near, city(0.0, 0.0)).unwrap();
    let load = |p: &Path| {
        let shells = proxybuild::shell::load(p, &proxybuild::shell::LoadOptions::default()).unwrap();
        assert_eq!(shells.len(), 1);
        shells.into_iter().next().unwrap()
    };
    let (a, b) = (load(&far), load(&near));
    assert_eq!((a.faces.len(), a.edges.len()), (b.faces.len(), b.edges.len()));
    assert!((a.origin.x - 25_496_123.456).abs() < 20.0, "the shell knows where it is: {}", a.origin);
    let shift = a.origin - b.origin;
    let worst = a.vertices.iter().zip(&b.vertices).map(|(p, q)| (*p - *q).abs().max_element()).fold(0.0, f64::max);
    assert!(worst < 1e-6, "local coordinates agree to 1 µm: off by {worst} m (shift {shift})");
    // Built and written as CityJSON: the vertices are back at 25.5 million metres.
    let out = tmp.path().join("out");
    let o = run(&[
        "batch",
        far.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--style",
        "a house",
        "--format",
        "cityjson",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(out.join("helsinki.city.json")).unwrap()).unwrap();
    let (scale, translate) = (&doc["transform"]["scale"], &doc["transform"]["translate"]);
    let xs: Vec<f64> = doc["vertices"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v[0].as_f64().unwrap() * scale[0].as_f64().unwrap() + translate[0].as_f64().unwrap())
        .collect();
    let (lo, hi) = xs.iter().fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(*x), b.max(*x)));
    assert!(lo > 25_496_100.0 && hi < 25_496_150.0, "written where it stands: {lo}..{hi}");
    assert!(doc["metadata"]["referenceSystem"].as_str().unwrap().ends_with("3879"), "{}", doc["metadata"]);
}

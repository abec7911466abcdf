//! End-to-end: `tools/fetch-fixtures` fills the fixture cache for a clone without
//! `../shared/data`, verifying every file against its pinned sha256, and the tests find the
//! fixtures in the order the README gives. The "network" is a `file://` mirror laid out as the
//! sources are (`REPO/COMMIT/PATH`), built from the fixtures this machine has: the pins' hashes
//! are checked against the real files, and a corrupted download is refused.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::{find_fixtures, fixture_places, shared_data};

fn tool() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/fetch-fixtures")
}

fn fetch(args: &[&str]) -> Output {
    Command::new("python3").arg(tool()).args(args).output().expect("run python3 tools/fetch-fixtures")
}

/// The pins: (name under the cache, repository, commit, path in the repository).
fn pins() -> Vec<(String, String, String, String)> {
    let o = fetch(&["--list"]);
    assert!(o.status.success(), "--list: {}", common::stderr(&o));
    common::stdout(&o)
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).expect("a pin is JSON");
            let s = |k: &str| v[k].as_str().expect("pin field").to_string();
            (s("name"), s("repo"), s("commit"), s("path"))
        })
        .collect()
}

/// A mirror of every pinned source, made of this machine's fixtures.
fn mirror(root: &Path) -> Vec<(String, PathBuf)> {
    let data = shared_data();
    pins()
        .into_iter()
        .map(|(name, repo, commit, path)| {
            let at = root.join(&repo).join(&commit).join(&path);
            std::fs::create_dir_all(at.parent().unwrap()).unwrap();
            std::fs::copy(data.join(&name), &at).unwrap_or_else(|e| panic!("{name}: {e}"));
            (name, at)
        })
        .collect()
}

#[test]
fn every_fixture_is_pinned_fetched_and_verified_into_the_cache() {
    let tmp = tempfile::tempdir().unwrap();
    let (web, cache) = (tmp.path().join("web"), tmp.path().join("cache"));
    let files = mirror(&web);
    // Every file the shared folder has is pinned (none left for a clone to miss).
    let data = shared_data();
    let mut on_disk: Vec<String> = ["cityjson", "citygml", "obj"]
        .iter()
        .flat_map(|d| {
            std::fs::read_dir(data.join(d))
                .unwrap()
                .map(move |e| format!("{d}/{}", e.unwrap().file_name().to_string_lossy()))
        })
        .collect();
    let mut pinned: Vec<String> = files.iter().map(|(n, _)| n.clone()).collect();
    on_disk.sort();
    pinned.sort();
    assert_eq!(pinned, on_disk, "tools/fetch-fixtures pins exactly the fixtures the tests read");

    let base = format!("file://{}", web.display());
    let o = fetch(&["--base-url", &base, "--dest", cache.to_str().unwrap()]);
    assert!(o.status.success(), "fetch failed: {}", common::stderr(&o));
    assert_eq!(common::stdout(&o).trim(), cache.to_str().unwrap(), "it says where it put them");
    for (name, _) in &files {
        assert_eq!(std::fs::read(cache.join(name)).unwrap(), std::fs::read(data.join(name)).unwrap(), "{name}");
    }
    // The tests would find them there when nothing else has them.
    let places = fixture_places(None, tmp.path().join("no-shared-data"), Some(cache.clone()));
    assert_eq!(find_fixtures(&places), Some(cache.clone()));

    // A second run downloads nothing: the source may be gone.
    let o = fetch(&["--base-url", "file:///nonexistent-mirror", "--dest", cache.to_str().unwrap()]);
    assert!(o.status.success(), "cached run failed: {}", common::stderr(&o));
    assert!(common::stderr(&o).contains("already there"));

    // A download that does not match its pin is refused by name and not kept.
    let (name, at) = files.iter().find(|(n, _)| n.ends_with(".obj")).unwrap();
    let mut bytes = std::fs::read(at).unwrap();
    bytes.truncate(bytes.len() / 2);
    std::fs::write(at, bytes).unwrap();
    std::fs::remove_file(cache.join(name)).unwrap();
    let o = fetch(&["--base-url", &base, "--dest", cache.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = common::stderr(&o);
    assert!(err.contains(name.as_str()) && err.contains("sha256"), "{err}");
    assert!(!cache.join(name).exists(), "a file that does not verify is not kept");
    let leftovers: Vec<_> = std::fs::read_dir(cache.join("obj")).unwrap().collect();
    assert!(leftovers.is_empty(), "no temporary file left: {leftovers:?}");

    // A JSON fixture re-indented (the same data) still verifies: its hash is over the content.
    let (name, at) = files.iter().find(|(n, _)| n.ends_with("3dbag_b2.city.json")).unwrap();
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(at).unwrap()).unwrap();
    std::fs::write(at, serde_json::to_string_pretty(&doc).unwrap()).unwrap();
    std::fs::remove_file(cache.join(name)).unwrap();
    let o = fetch(&["--base-url", &base, "--dest", cache.to_str().unwrap()]);
    assert!(common::stderr(&o).contains(&format!("fetched  {name}")), "{}", common::stderr(&o));
}

#[test]
fn the_fixtures_are_looked_for_in_the_variable_then_beside_the_project_then_the_cache() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = |n: &str, with: bool| {
        let p = tmp.path().join(n);
        if with {
            std::fs::create_dir_all(p.join("cityjson")).unwrap();
        }
        p
    };
    let (env, beside, cache) = (dir("env", true), dir("beside", true), dir("cache", true));
    let find = |e: Option<&PathBuf>, b: &PathBuf, c: Option<&PathBuf>| {
        find_fixtures(&fixture_places(e.cloned(), b.clone(), c.cloned()))
    };
    assert_eq!(find(Some(&env), &beside, Some(&cache)), Some(env.clone()));
    assert_eq!(find(None, &beside, Some(&cache)), Some(beside.clone()));
    let (no_env, no_beside) = (dir("no-env", false), dir("no-beside", false));
    assert_eq!(find(Some(&no_env), &no_beside, Some(&cache)), Some(cache.clone()));
    assert_eq!(find(Some(&no_env), &no_beside, None), None);
}

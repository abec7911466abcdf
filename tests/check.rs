//! End-to-end: `proxybuild check` on recipes that name real shells: compiler-style lines with
//! stable codes and positions, exit 1 on errors, 0 when clean, JSON with spans.

mod common;

use std::path::Path;

use common::*;
use serde_json::Value;

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

fn house() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/house.obj").to_string_lossy().into_owned()
}

#[test]
fn a_clean_recipe_passes() {
    let dir = tempfile::tempdir().unwrap();
    let r = write(
        dir.path(),
        "ok.proxy",
        &format!(
            "# ok\nshell \"{}\"\nstyle \"a medieval house\"\noutput \"out/house.glb\"\nseed 7\nface 7 = window\nfaces 0..2 = empty_wall\nedge 20 = pillar\nwindow.head_profile = arched\nface 7 window.mullion_grid = [2, 3]\n",
            house()
        ),
    );
    let o = run(&["check", &r]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    // Clean: no error or warning (the build's information, such as where walls were cut, may
    // be there).
    assert!(stdout(&o).lines().all(|l| l.contains(": info[")), "{}", stdout(&o));
    let o = run(&["check", &r, "--no-build"]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    assert_eq!(stdout(&o), "");
}

#[test]
fn errors_name_file_line_column_and_code() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "shell \"{}\"\nface 8 = window\nedge 3 = window\nwindow.recess_depth_m = 2\nfase 1 = floor\noutput \"../x.glb\"\nface 1 = floor\nface 1 = flat_roof\npartition off\n",
        house()
    );
    let r = write(dir.path(), "bad.proxy", &text);
    let o = run(&["check", &r]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let out = stdout(&o);
    let lines: Vec<&str> = out.lines().collect();
    let expect = [
        format!("{r}:2:6: error[unknown-slot]: there is no face 8: the shell has 8 faces, ids 0..7"),
        format!("{r}:3:10: error[role-kind-mismatch]:"),
        format!("{r}:4:25: error[param-out-of-range]: window.recess_depth_m: 2 is outside 0.05..0.4"),
        format!("{r}:5:1: error[parse-error]: unknown statement 'fase'"),
        format!("{r}:6:8: error[output-outside-workspace]:"),
        format!("{r}:8:1: warning[duplicate]: face 1 already has a role from line 7; this one wins"),
    ];
    assert_eq!(lines.len(), expect.len(), "{out}");
    for (l, e) in lines.iter().zip(&expect) {
        assert!(l.starts_with(e.as_str()), "{l}\n  expected {e}");
    }
    // JSON: the same diagnostics with spans.
    let o = run(&["check", &r, "--json"]);
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let d = &v[0]["diagnostics"];
    assert_eq!(d.as_array().unwrap().len(), 6);
    assert_eq!(d[0]["code"], "unknown-slot");
    assert_eq!(
        (d[0]["span"]["line"].as_u64(), d[0]["span"]["col"].as_u64(), d[0]["span"]["end_col"].as_u64()),
        (Some(2), Some(6), Some(7))
    );
    let start = d[0]["span"]["start"].as_u64().unwrap() as usize;
    assert_eq!(&text[start..start + 1], "8");
    assert_eq!(d[5]["severity"], "warning");
}

#[test]
fn shell_problems_point_at_the_shell_statement() {
    let dir = tempfile::tempdir().unwrap();
    let city = shared_data().join("cityjson/3dbag_b2.city.json").to_string_lossy().into_owned();
    std::fs::write(dir.path().join("broken.obj"), "v 0 0 0\nf 1 2 9\n").unwrap();
    let cases = [
        ("missing.proxy", "seed 1\nshell \"nowhere/house.obj\"\n".to_string(), "2:7: error[shell-not-found]: "),
        ("broken.proxy", "shell \"broken.obj\"\n".to_string(), "1:7: error[shell-unreadable]: "),
        (
            "object.proxy",
            format!("shell \"{city}\"\nobject \"NL.IMBAG.Pand.0503100000028341-9\"\n"),
            "2:8: error[unknown-object]: ",
        ),
        ("which.proxy", format!("shell \"{city}\"\n"), "1:7: error[unknown-object]: "),
        ("none.proxy", "style \"gothic\"\n".to_string(), "1:1: error[missing-shell]: "),
    ];
    for (name, text, want) in &cases {
        let r = write(dir.path(), name, text);
        let o = run(&["check", &r]);
        assert_eq!(o.status.code(), Some(1), "{name}: {}", stderr(&o));
        let out = stdout(&o);
        assert!(out.starts_with(&format!("{r}:{want}")), "{name}: {out}");
    }
    // The unreadable shell's message is the loader's, with the line.
    let o = run(&["check", &dir.path().join("broken.proxy").to_string_lossy()]);
    assert!(stdout(&o).contains("broken.obj:2"), "{}", stdout(&o));
    // Naming the object makes the multi-building file fine, and slots are checked against it.
    let r = write(
        dir.path(),
        "named.proxy",
        &format!(
            "shell \"{city}\"\nobject \"NL.IMBAG.Pand.0503100000028341-0\"\nface 38 = flat_roof\nface 39 = flat_roof\npartition off\n"
        ),
    );
    let o = run(&["check", &r]);
    assert_eq!(stdout(&o).lines().count(), 1, "{}", stdout(&o));
    assert!(
        stdout(&o).contains(":4:6: error[unknown-slot]: there is no face 39: the shell has 39 faces"),
        "{}",
        stdout(&o)
    );
    // Several files in one call; an unreadable recipe is exit 2.
    let o = run(&[
        "check",
        &dir.path().join("none.proxy").to_string_lossy(),
        &dir.path().join("named.proxy").to_string_lossy(),
    ]);
    assert_eq!(stdout(&o).lines().count(), 2);
    let o = run(&["check", &dir.path().join("absent.proxy").to_string_lossy()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("absent.proxy"), "{}", stderr(&o));
}

#[test]
fn every_code_is_documented() {
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/diagnostics.md")).unwrap();
    for code in proxybuild::recipe::check::CODES.iter().chain(proxybuild::engine::CODES) {
        assert!(doc.contains(&format!("| `{code}` |")), "{code} is in docs/diagnostics.md");
    }
}

#[test]
fn includes_bring_statements_and_report_on_their_line() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("styles")).unwrap();
    write(
        dir.path(),
        "styles/timber.proxy",
        "style \"a medieval house\"\nwindo.head_profile = arched\nfase 2 = floor\n",
    );
    let r = write(
        dir.path(),
        "r.proxy",
        &format!("shell \"{}\"\ninclude \"styles/timber.proxy\"\ninclude \"styles/none.proxy\"\n", house()),
    );
    let o = run(&["check", &r]);
    let out = stdout(&o);
    assert!(!o.status.success());
    assert!(out.contains("r.proxy:2:1: error[unknown-role]: 'windo' is not a role"), "{out}");
    assert!(
        out.contains("r.proxy:2:1: error[parse-error]: in styles/timber.proxy:3:1: unknown statement 'fase'"),
        "{out}"
    );
    assert!(out.contains("r.proxy:3:1: error[include-not-found]: styles/none.proxy"), "{out}");
}

/// `check` reports what `build` would, `--no-build` too: `asset` statements against the
/// library (the user's `--assets` folder too) and the style words that matched nothing.
#[test]
fn assets_and_style_words_are_checked_as_build_does() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib");
    std::fs::create_dir(&lib).unwrap();
    std::fs::write(
        lib.join("mine.toml"),
        "[[asset]]\nid = \"my_window\"\nroles = [\"window\"]\nfamily = \"my window\"\ndescription = \"mine\"\nstyle_tags = []\nmaterials = { frame = \"oak\" }\nsize = [1.0, 1.5, 0.1]\ngenerator = \"window\"\n",
    )
    .unwrap();
    let r = write(
        dir.path(),
        "r.proxy",
        &format!(
            "shell \"{}\"\nstyle \"a cosy victorian house\"\nface 3 asset = \"my_window\"\nface 4 asset = \"win_shopfrnt\"\nedge 3 asset = \"win_plain\"\n",
            house()
        ),
    );
    let o = run(&["check", &r]);
    let out = stdout(&o);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(out.contains("r.proxy:2:7: info[style-unmatched]: 'cosy' matched nothing"), "{out}");
    assert!(out.contains("r.proxy:3:") && out.contains("no asset 'my_window'"), "without --assets: {out}");
    assert!(out.contains("r.proxy:4:") && out.contains("did you mean 'win_shopfront'"), "{out}");
    assert!(out.contains("r.proxy:5:") && out.contains("asset-role-mismatch"), "{out}");
    let quick = stdout(&run(&["check", &r, "--no-build"]));
    assert!(quick.lines().count() >= 4 && quick.lines().all(|l| out.contains(l)), "{quick}\nin\n{out}");
    let o = run(&["check", &r, "--assets", lib.to_str().unwrap()]);
    let out = stdout(&o);
    assert!(!out.contains("my_window"), "the user's asset is known with --assets: {out}");
    assert!(out.contains("win_shopfrnt") && out.contains("asset-role-mismatch"), "{out}");
}

/// `check` builds as `build` does (writing nothing) and reports every diagnostic `build` gives:
/// the slots' (collisions, infeasible slots) and the recipe's; `--no-build` only those known
/// before the proxy is predicted.
#[test]
fn check_reports_every_diagnostic_build_does() {
    let dir = tempfile::tempdir().unwrap();
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let text = std::fs::read_to_string(example.join("arcade_hall.proxy"))
        .unwrap()
        .replace("shell \"arcade_hall.obj\"", &format!("shell \"{}\"", example.join("arcade_hall.obj").display()));
    let r = write(dir.path(), "hall.proxy", &text);
    let glb = dir.path().join("hall.glb");
    let b = run(&["build", &r, "-o", glb.to_str().unwrap(), "--json"]);
    assert!(b.status.success(), "{}", stderr(&b));
    let built: Value = serde_json::from_slice(&b.stdout).unwrap();
    let mut want: Vec<String> =
        built["diagnostics"].as_array().unwrap().iter().map(|d| d["message"].as_str().unwrap().to_string()).collect();
    assert!(want.iter().any(|m| m.contains("collides")), "the example has collisions to report: {want:?}");
    // build prints the recipe's own diagnostics on stderr.
    let recipe_lines: Vec<String> = stderr(&b).lines().filter(|l| l.starts_with(&r)).map(str::to_string).collect();
    assert!(!recipe_lines.is_empty(), "{}", stderr(&b));
    std::fs::remove_file(&glb).unwrap();

    let o = run(&["check", &r, "--json"]);
    assert_eq!(o.status.code(), Some(0), "warnings only: {}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let d = v[0]["diagnostics"].as_array().unwrap();
    let mut got: Vec<String> =
        d.iter().filter(|d| d.get("slots").is_some()).map(|d| d["message"].as_str().unwrap().to_string()).collect();
    want.sort();
    got.sort();
    assert_eq!(got, want, "the slots' diagnostics are build's");
    let text_out = stdout(&run(&["check", &r]));
    for l in &recipe_lines {
        assert!(text_out.contains(l.as_str()), "{l} in {text_out}");
    }
    assert!(!glb.exists() && !dir.path().join("out").exists(), "check writes nothing");

    let quick = stdout(&run(&["check", &r, "--no-build"]));
    assert!(!quick.contains("collision"), "{quick}");
    assert!(
        quick.contains("style-unmatched") || recipe_lines.iter().all(|l| !l.contains("style-unmatched")),
        "{quick}"
    );
}

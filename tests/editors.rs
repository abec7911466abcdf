//! The VS Code extension, checked without VS Code: `npm test` in editors/vscode runs `tsc
//! --noEmit`, the unit tests of the server lookup (node --test), the TextMate grammar tests
//! (vscode-tmgrammar-test) and `vsce package`, which must produce the .vsix.

use std::path::PathBuf;
use std::process::Command;

#[test]
fn the_vscode_extension_type_checks_tests_and_packages() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("editors/vscode");
    if !dir.join("node_modules/.bin/vsce").exists() {
        // From the lock file (`.ci/run` does this beforehand too).
        let ok = Command::new("npm")
            .args(["ci", "--no-audit", "--no-fund"])
            .current_dir(&dir)
            .status()
            .is_ok_and(|s| s.success());
        assert!(ok, "`npm ci` in editors/vscode failed: Node.js 20 and npm are needed");
    }
    let vsix = dir.join("proxybuild.vsix");
    let _ = std::fs::remove_file(&vsix);
    let o = Command::new("npm").arg("test").current_dir(&dir).output().expect("npm runs");
    let log = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "npm test failed:\n{log}");
    // Every unit test of test/*.test.ts ran and passed.
    let mut tests = 0;
    for e in std::fs::read_dir(dir.join("test")).unwrap() {
        let p = e.unwrap().path();
        if p.to_string_lossy().ends_with(".test.ts") {
            tests += std::fs::read_to_string(&p).unwrap().matches("\ntest(").count();
        }
    }
    assert!(tests >= 13, "{tests} unit tests found");
    assert!(
        log.contains(&format!("# pass {tests}\n")) && log.contains("# fail 0"),
        "the {tests} unit tests ran:\n{log}"
    );
    assert!(!log.contains("failed"), "{log}");
    let bytes = std::fs::read(&vsix).expect("vsce wrote the .vsix");
    assert_eq!(&bytes[..2], b"PK", "a .vsix is a zip");
}

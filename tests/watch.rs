//! `proxybuild watch`: builds the recipe, then rebuilds it when the recipe or its shell changes
//! (including an atomic rename and a delete-then-create), with compiler-style diagnostics and a
//! line per rebuild; a failed build keeps the last good GLB.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples").join(name)
}

struct Watch {
    child: Child,
    lines: mpsc::Receiver<String>,
}

impl Watch {
    /// `proxybuild watch ARGS`, its stdout read line by line.
    fn start(args: &[&std::ffi::OsStr]) -> Watch {
        let mut child = Command::new(env!("CARGO_BIN_EXE_proxybuild"))
            .arg("watch")
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let out = child.stdout.take().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for l in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(l).is_err() {
                    break;
                }
            }
        });
        Watch { child, lines: rx }
    }

    /// Lines up to and including the first that contains `want`.
    fn until(&self, want: &str) -> Vec<String> {
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut got = Vec::new();
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(l) => {
                    let done = l.contains(want);
                    got.push(l);
                    if done {
                        return got;
                    }
                }
                Err(_) => panic!("no line with {want:?} within 60 s; got {got:?}"),
            }
        }
    }
}

impl Drop for Watch {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn watch_rebuilds_on_recipe_and_shell_changes() {
    let dir = tempfile::tempdir().unwrap();
    let shell = dir.path().join("house.obj");
    std::fs::copy(example("house.obj"), &shell).unwrap();
    let recipe = dir.path().join("house.proxy");
    let good = "shell \"house.obj\"\nstyle \"a modern house\"\noutput \"out/house.glb\"\n";
    std::fs::write(&recipe, good).unwrap();
    let w = Watch::start(&[recipe.as_os_str()]);
    let first = w.until("watching 1 recipe");
    assert!(
        first.iter().any(|l| l.contains("house.proxy: rebuilt in")
            && l.contains("shell loaded")
            && l.ends_with("out/house.glb")),
        "{first:?}"
    );
    let glb = dir.path().join("out/house.glb");
    let good_bytes = std::fs::read(&glb).unwrap();

    // A recipe edit: rebuilt; an error: reported with its line, the last good GLB kept.
    std::fs::write(&recipe, format!("{good}face 99 = window\n")).unwrap();
    let l = w.until("not built");
    assert!(l.iter().any(|x| x.contains("house.proxy:4:6: error[unknown-slot]")), "{l:?}");
    assert_eq!(std::fs::read(&glb).unwrap(), good_bytes);
    std::fs::write(&recipe, format!("{good}window.head_profile = arched\n")).unwrap();
    let l = w.until("rebuilt in");
    assert!(!l.last().unwrap().contains("shell loaded"), "the shell did not change: {l:?}");

    // The shell saved by another tool: written to a temporary file and renamed over it.
    let tmp = dir.path().join(".house.obj.tmp");
    std::fs::copy(example("timber_house.obj"), &tmp).unwrap();
    std::fs::rename(&tmp, &shell).unwrap();
    let l = w.until("rebuilt in");
    assert!(l.last().unwrap().contains("shell loaded"), "{l:?}");

    // Deleted: shell-not-found; created again: clean.
    std::fs::remove_file(&shell).unwrap();
    let l = w.until("not built");
    assert!(l.iter().any(|x| x.contains("house.proxy:1:7: error[shell-not-found]")), "{l:?}");
    std::fs::copy(example("house.obj"), &shell).unwrap();
    let l = w.until("rebuilt in");
    assert!(l.last().unwrap().contains("shell loaded"), "{l:?}");
}

#[test]
fn watch_reloads_the_asset_folder() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(example("house.obj"), dir.path().join("house.obj")).unwrap();
    let assets = dir.path().join("my_assets");
    std::fs::create_dir(&assets).unwrap();
    let recipe = dir.path().join("house.proxy");
    std::fs::write(&recipe, "shell \"house.obj\"\nface 3 = window\nface 3 asset = \"my_casement\"\n").unwrap();
    let w = Watch::start(&[recipe.as_os_str(), "--assets".as_ref(), assets.as_os_str()]);
    let l = w.until("watching");
    assert!(l.iter().any(|x| x.contains("error[unknown-asset]: no asset 'my_casement'")), "{l:?}");
    // The catalog entry appears: the library is reloaded and the recipe rebuilt with it.
    let entry = "[[asset]]\nid = \"my_casement\"\nroles = [\"window\"]\nfamily = \"casement\"\ndescription = \"my own casement\"\nstyle_tags = [\"modern\"]\nmaterials = { frame = \"oak\", glass = \"glass\", sill = \"oak\" }\nsize = [0.9, 1.2, 0.12]\ngenerator = \"window\"\nkind = \"casement\"\n";
    std::fs::write(assets.join("mine.toml"), entry).unwrap();
    let l = w.until("rebuilt in");
    assert!(!l.iter().any(|x| x.contains("unknown-asset")), "{l:?}");
    // A broken catalog: reported, the previous library kept.
    std::fs::write(assets.join("mine.toml"), "[[asset]]\nid = 3\n").unwrap();
    let l = w.until("previous library is kept");
    assert!(l.iter().any(|x| x.contains("mine.toml")), "{l:?}");
}

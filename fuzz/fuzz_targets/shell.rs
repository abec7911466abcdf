//! Every shell reader on arbitrary bytes: never a panic, and a shell that reads builds its
//! face–edge graph. By default the first byte picks the format (by the file name the readers
//! see) and the rest is the file; with `PROXYBUILD_FUZZ_READER` set to `obj`, `gltf`, `glb`,
//! `cityjson`, `cityjsonseq` or `citygml` every input is a whole file for that one reader (one
//! run per reader, for per-reader figures: `docs/limits.md`).
#![no_main]

use std::path::Path;
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use proxybuild::shell::{self, LoadOptions};

const READERS: [(&str, &str); 6] = [
    ("obj", "f.obj"),
    ("gltf", "f.gltf"),
    ("glb", "f.glb"),
    ("cityjson", "f.city.json"),
    ("cityjsonseq", "f.city.jsonl"),
    ("citygml", "f.gml"),
];

/// The file name of the reader `PROXYBUILD_FUZZ_READER` fixes, if any (an unknown name stops the
/// run at once rather than fuzzing the wrong thing).
fn fixed_reader() -> Option<&'static str> {
    static FIXED: OnceLock<Option<&'static str>> = OnceLock::new();
    *FIXED.get_or_init(|| {
        let want = std::env::var("PROXYBUILD_FUZZ_READER").ok()?;
        match READERS.iter().find(|(name, _)| *name == want) {
            Some((_, file)) => Some(*file),
            None => panic!("PROXYBUILD_FUZZ_READER={want}: not one of {:?}", READERS.map(|r| r.0)),
        }
    })
}

fuzz_target!(|data: &[u8]| {
    let (name, bytes) = match fixed_reader() {
        Some(name) => (name, data),
        None => {
            let Some((&pick, bytes)) = data.split_first() else { return };
            (READERS[pick as usize % READERS.len()].1, bytes)
        }
    };
    // No folder is the shell's: a glTF buffer URI can name no file.
    let opts = LoadOptions { root: Some(std::env::temp_dir().join("proxybuild-fuzz-empty")), ..Default::default() };
    let Ok(raws) = shell::parse_bytes(Path::new(name), bytes, &opts) else { return };
    for raw in raws {
        if let Ok(s) = shell::topology::build_shell(raw, opts.weld_relative) {
            let g = proxybuild::graph::build(&s);
            assert_eq!(g.faces.len(), s.faces.len());
        }
    }
});

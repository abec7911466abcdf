//! Every shell reader on arbitrary bytes: never a panic, and a shell that reads builds its
//! face–edge graph. The first byte picks the format (by the file name the readers see); the
//! rest is the file.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use proxybuild::shell::{self, LoadOptions};

const NAMES: [&str; 6] = ["f.obj", "f.gltf", "f.glb", "f.city.json", "f.city.jsonl", "f.gml"];

fuzz_target!(|data: &[u8]| {
    let Some((&pick, bytes)) = data.split_first() else { return };
    let path = Path::new(NAMES[pick as usize % NAMES.len()]);
    // No folder is the shell's: a glTF buffer URI can name no file.
    let opts = LoadOptions { root: Some(std::env::temp_dir().join("proxybuild-fuzz-empty")), ..Default::default() };
    let Ok(raws) = shell::parse_bytes(path, bytes, &opts) else { return };
    for raw in raws {
        if let Ok(s) = shell::topology::build_shell(raw, opts.weld_relative) {
            let g = proxybuild::graph::build(&s);
            assert_eq!(g.faces.len(), s.faces.len());
        }
    }
});

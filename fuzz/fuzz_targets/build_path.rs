//! The whole build path on cases the fuzzer's bytes choose (`proxybuild::soak`): every choice
//! of a case — the generated building, the perturbations and their sizes, the style words, the
//! pins and their values, the overrides, the facade sizes, the level of detail — is read from the
//! input, so coverage guides them. The case is built through the engine as `build` builds it,
//! and a panic, a cancellation or an output that does not parse or is not finite is a crash.
//! `proxybuild bench --fuzz N` runs the same cases from a seed instead (`docs/limits.md`).
#![no_main]

use std::path::Path;
use std::sync::{Mutex, OnceLock};

use libfuzzer_sys::fuzz_target;
use proxybuild::attrs::rules::RuleBook;
use proxybuild::engine::{Engine, Settings};
use proxybuild::params::ParamTable;
use proxybuild::soak::{Case, Verdict};

/// An RNG that hands out the input's bytes, then zeros.
struct Bytes<'a>(&'a [u8]);

impl rand::RngCore for Bytes<'_> {
    fn next_u32(&mut self) -> u32 {
        let mut b = [0u8; 4];
        self.fill_bytes(&mut b);
        u32::from_le_bytes(b)
    }
    fn next_u64(&mut self) -> u64 {
        let mut b = [0u8; 8];
        self.fill_bytes(&mut b);
        u64::from_le_bytes(b)
    }
    fn fill_bytes(&mut self, dst: &mut [u8]) {
        let n = dst.len().min(self.0.len());
        dst[..n].copy_from_slice(&self.0[..n]);
        dst[n..].fill(0);
        self.0 = &self.0[n..];
    }
}

struct World {
    engine: Mutex<Engine>,
    book: RuleBook,
    params: ParamTable,
}

fn world() -> &'static World {
    static W: OnceLock<World> = OnceLock::new();
    W.get_or_init(|| {
        let settings = Settings { allow_outside_shells: true, textures: false, ..Default::default() };
        let params = ParamTable::shipped();
        World {
            engine: Mutex::new(Engine::shipped(settings).expect("the shipped engine")),
            book: RuleBook::shipped(&params).expect("the shipped style rules"),
            params,
        }
    })
}

fuzz_target!(|data: &[u8]| {
    let w = world();
    let case = Case::draw_with(0, 0, &mut Bytes(data), &w.book, &w.params);
    let mut engine = w.engine.lock().unwrap_or_else(|e| e.into_inner());
    let dir = std::env::temp_dir().join("proxybuild-fuzz-build");
    let (verdict, _) = proxybuild::soak::run(&mut engine, &case, Path::new(&dir));
    if let Verdict::Fault { .. } | Verdict::BadOutput { .. } = verdict {
        panic!("{verdict:?}\n{}\nperturbations {:?}", case.recipe, case.perturbations);
    }
});

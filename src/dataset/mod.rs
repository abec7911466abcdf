//! Labelled shells for training and evaluation: the procedural building generator, the facade
//! partitioner it uses, and the dataset writer with its card.

pub mod facade;
pub mod generator;

pub mod labelled;
pub mod partition;
pub mod perturb;
pub mod tile;
pub mod window_parts;

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

/// Fractions of the buildings in each split, in order train, val, test.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Splits {
    pub train: f64,
    pub val: f64,
    pub test: f64,
}

impl Default for Splits {
    fn default() -> Self {
        Splits { train: 0.8, val: 0.1, test: 0.1 }
    }
}

impl Splits {
    /// Parse `train=0.8,val=0.1,test=0.1`.
    pub fn parse(s: &str) -> Result<Splits, String> {
        let mut out = Splits { train: 0.0, val: 0.0, test: 0.0 };
        for part in s.split(',') {
            let (k, v) = part.split_once('=').ok_or_else(|| format!("'{part}' is not NAME=FRACTION"))?;
            let v: f64 = v.trim().parse().map_err(|_| format!("'{v}' is not a number"))?;
            if !(0.0..=1.0).contains(&v) {
                return Err(format!("{k}={v} is not in [0, 1]"));
            }
            match k.trim() {
                "train" => out.train = v,
                "val" => out.val = v,
                "test" => out.test = v,
                other => return Err(format!("unknown split '{other}' (train, val, test)")),
            }
        }
        if (out.train + out.val + out.test - 1.0).abs() > 1e-9 {
            return Err("the fractions must add up to 1".into());
        }
        Ok(out)
    }

    /// The split of building `i` of `n`: the first buildings train, then val, then test.
    pub fn of(&self, i: usize, n: usize) -> &'static str {
        let n_train = (self.train * n as f64).round() as usize;
        let n_val = (self.val * n as f64).round() as usize;
        if i < n_train {
            "train"
        } else if i < n_train + n_val {
            "val"
        } else {
            "test"
        }
    }
}

#[derive(Debug, Default, Serialize)]
pub struct SplitCard {
    pub buildings: usize,
    pub face_slots: usize,
    pub edge_slots: usize,
    pub face_roles: BTreeMap<&'static str, usize>,
    pub edge_roles: BTreeMap<&'static str, usize>,
}

/// `card.json`: the dataset's size and role counts per split, what was drawn, the settings.
#[derive(Debug, Serialize)]
pub struct Card {
    pub generator: &'static str,
    pub seed: u64,
    pub count: usize,
    pub splits: Splits,
    pub per_split: BTreeMap<&'static str, SplitCard>,
    pub footprints: BTreeMap<&'static str, usize>,
    pub roofs: BTreeMap<&'static str, usize>,
    pub facades: BTreeMap<&'static str, usize>,
    pub extras: BTreeMap<&'static str, usize>,
    /// The paper's training data (BuildingNet-derived): 1K buildings, 126K face and 168K edge slots.
    pub paper: BTreeMap<&'static str, usize>,
}

/// Generate `count` buildings into `dir/{train,val,test}/` and write `dir/card.json` and
/// `dir/buildings.jsonl` (one line per building: name, split, slot counts, what was drawn).
/// `progress` is called after each building.
pub fn write_dataset(
    dir: &Path,
    count: usize,
    seed: u64,
    splits: Splits,
    mut progress: impl FnMut(usize),
) -> std::io::Result<Card> {
    let mut card = Card {
        generator: concat!("proxybuild ", env!("CARGO_PKG_VERSION")),
        seed,
        count,
        splits,
        per_split: BTreeMap::new(),
        footprints: BTreeMap::new(),
        roofs: BTreeMap::new(),
        facades: BTreeMap::new(),
        extras: BTreeMap::new(),
        paper: [("buildings", 1000), ("face_slots", 126_000), ("edge_slots", 168_000)].into_iter().collect(),
    };
    for s in ["train", "val", "test"] {
        std::fs::create_dir_all(dir.join(s))?;
        card.per_split.insert(s, SplitCard::default());
    }
    let mut index = String::new();
    for i in 0..count {
        let (shell, traits) = generator::generate(seed, i);
        let split = splits.of(i, count);
        shell.write(&dir.join(split))?;
        let line = serde_json::json!({"name": shell.name, "split": split, "faces": shell.labels.faces.len(), "edges": shell.labels.edges.len(), "traits": &traits});
        index.push_str(&line.to_string());
        index.push('\n');
        let sc = card.per_split.entry(split).or_default();
        sc.buildings += 1;
        sc.face_slots += shell.labels.faces.len();
        sc.edge_slots += shell.labels.edges.len();
        for r in &shell.labels.faces {
            *sc.face_roles.entry(r).or_default() += 1;
        }
        for e in &shell.labels.edges {
            *sc.edge_roles.entry(e.role).or_default() += 1;
        }
        *card.footprints.entry(traits.footprint).or_default() += 1;
        *card.roofs.entry(traits.roof).or_default() += 1;
        *card.facades.entry(traits.facade).or_default() += 1;
        for x in traits.extras {
            *card.extras.entry(x).or_default() += 1;
        }
        progress(i + 1);
    }
    crate::io::write_atomic(&dir.join("buildings.jsonl"), index.as_bytes())?;
    let json = serde_json::to_string_pretty(&card).map_err(std::io::Error::other)?;
    crate::io::write_atomic(&dir.join("card.json"), format!("{json}\n").as_bytes())?;
    Ok(card)
}

//! Labelled samples for training and evaluation: a dataset split (`DIR/SPLIT/*.obj` or
//! `*.city.json`, each with its `.labels.json`) read into graphs with role indices.

use std::path::{Path, PathBuf};

use crate::dataset::labelled::LabelsIn;
use crate::graph::{self, Graph};
use crate::roles::RoleTable;
use crate::shell::{self, LoadOptions};

/// One labelled graph.
pub struct Sample {
    pub name: String,
    pub shell: shell::Shell,
    pub graph: Graph,
    pub y_f: Vec<i64>,
    pub y_e: Vec<i64>,
}

#[derive(Debug, thiserror::Error)]
pub enum DataError {
    #[error("{0}: cannot read: {1}")]
    Io(PathBuf, std::io::Error),
    #[error("{0}")]
    Load(#[from] crate::error::LoadError),
    #[error("{0}: {1}")]
    Labels(PathBuf, String),
    #[error("{0}: no shells with labels (expected NAME.obj or NAME.city.json + NAME.labels.json)")]
    Empty(PathBuf),
}

/// Read every labelled shell of `dir/split` (sorted by name).
pub fn load_split(dir: &Path, split: &str, roles: &RoleTable) -> Result<Vec<Sample>, DataError> {
    let folder = dir.join(split);
    let mut names: Vec<PathBuf> = std::fs::read_dir(&folder)
        .map_err(|e| DataError::Io(folder.clone(), e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| shell_name(p).is_some())
        .collect();
    names.sort();
    let mut out = Vec::with_capacity(names.len());
    for obj in names {
        out.push(load_sample(&obj, roles)?);
    }
    if out.is_empty() {
        return Err(DataError::Empty(folder));
    }
    Ok(out)
}

/// The building's name of a dataset shell file: `NAME.obj`, or `NAME.city.json` (a shell
/// whose faces have holes).
pub fn shell_name(p: &Path) -> Option<&str> {
    let f = p.file_name()?.to_str()?;
    f.strip_suffix(".obj").or_else(|| f.strip_suffix(".city.json"))
}

pub fn load_sample(obj: &Path, roles: &RoleTable) -> Result<Sample, DataError> {
    let name = shell_name(obj).unwrap_or_default().to_string();
    let lp = obj.with_file_name(format!("{name}.labels.json"));
    let text = std::fs::read_to_string(&lp).map_err(|e| DataError::Io(lp.clone(), e))?;
    let labels: LabelsIn = serde_json::from_str(&text).map_err(|e| DataError::Labels(lp.clone(), e.to_string()))?;
    // A dataset's shells are Z up by construction: no detection.
    let shells = shell::load(obj, &LoadOptions { up: shell::UpAxis::Z, ..Default::default() })?;
    let Some(s) = shells.into_iter().next() else { return Err(DataError::Labels(lp, "no shell".into())) };
    let (faces, edges) = labels.for_shell(&s).map_err(|m| DataError::Labels(lp.clone(), m))?;
    let idx = |names: Vec<String>, face: bool| -> Result<Vec<i64>, DataError> {
        names
            .into_iter()
            .map(|n| {
                let i = if face { roles.face_index(&n) } else { roles.edge_index(&n) };
                i.map(|i| i as i64).ok_or_else(|| DataError::Labels(lp.clone(), format!("unknown role '{n}'")))
            })
            .collect()
    };
    Ok(Sample { name, graph: graph::build(&s), shell: s, y_f: idx(faces, true)?, y_e: idx(edges, false)? })
}

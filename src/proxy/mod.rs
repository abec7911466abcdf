//! Proxy prediction: the bigraph encoder, its model files, training, evaluation and the
//! geometric rule baseline. A model file is a burnpack (`NAME.bpk`) with a JSON sidecar
//! (`NAME.json`) that names the architecture version, its shape and the role table it was
//! trained for; a file that does not match is refused with a [`ModelError`].

pub mod baseline;
pub mod batch;
pub mod bench;
pub mod data;
pub mod eval;
pub mod infer;
mod matmul;
pub mod model;
pub mod report;
pub mod segment;
pub mod train;

use std::path::{Path, PathBuf};

use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::graph::{EDGE_DIM, FACE_DIM, Graph};
use crate::roles::RoleTable;
use batch::Batch;
use model::{Arch, Encoder};

/// The architecture version written into model files; bumped whenever the encoder changes shape.
pub const ARCH_VERSION: u32 = 2;
const FORMAT: &str = "proxybuild-bigraph-encoder";

/// The compute backend (pure-Rust CPU).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Backend {
    /// burn's Flex backend (default).
    #[default]
    Flex,
    /// burn's deprecated NdArray backend (needs the `ndarray` cargo feature).
    Ndarray,
}

impl Backend {
    pub fn device(self) -> Result<Device, ModelError> {
        match self {
            Backend::Flex => Ok(Device::flex()),
            #[cfg(feature = "ndarray")]
            #[allow(deprecated)]
            Backend::Ndarray => Ok(Device::ndarray()),
            #[cfg(not(feature = "ndarray"))]
            Backend::Ndarray => {
                Err(ModelError::Backend("this proxybuild was built without the `ndarray` feature".into()))
            }
        }
    }
}

/// The sidecar of a model file.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModelMeta {
    pub format: String,
    pub arch_version: u32,
    pub arch: Arch,
    pub face_features: usize,
    pub edge_features: usize,
    /// `RoleTable::fingerprint`, as a decimal string.
    pub role_fingerprint: String,
    pub face_roles: Vec<String>,
    pub edge_roles: Vec<String>,
    /// How it was trained (data, seed, epochs, validation accuracy).
    #[serde(default)]
    pub training: serde_json::Value,
}

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{path}: cannot read model file: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: not a proxybuild model description: {message}")]
    Meta { path: PathBuf, message: String },
    #[error(
        "{path}: model is for architecture version {found}, this proxybuild reads version {ARCH_VERSION}; retrain it (README: retraining)"
    )]
    Version { path: PathBuf, found: u32 },
    #[error(
        "{path}: model was trained for another role table ({found}), not rules/roles.toml ({expected}); retrain it"
    )]
    Roles { path: PathBuf, found: String, expected: String },
    #[error("{path}: model weights are damaged or do not fit its description: {message}")]
    Weights { path: PathBuf, message: String },
    #[error("{0}")]
    Backend(String),
}

/// A loaded encoder ready to predict.
pub struct Model {
    pub meta: ModelMeta,
    encoder: Encoder,
    device: Device,
    /// The encoder's weights as plain rows for prediction ([`infer`]); `None` predicts through
    /// burn on `device` (the NdArray backend, chosen by name).
    inference: Option<infer::Inference>,
    /// The role table it predicts (its slope ranges rule roles out).
    roles: RoleTable,
    /// Give the network's probabilities as they are, without the slope ranges.
    pub raw: bool,
}

/// Role probabilities of one shell's faces and edges, in the order of the role table.
#[derive(Debug, Clone)]
pub struct Prediction {
    pub face: Vec<Vec<f32>>,
    pub edge: Vec<Vec<f32>>,
    /// The network's face logits (empty where a prediction did not come from the network), so
    /// that the slope ranges can be applied where the admissible roles' probabilities underflowed.
    pub face_logits: Vec<Vec<f32>>,
}

impl Prediction {
    pub fn face_roles(&self) -> Vec<usize> {
        self.face.iter().map(|p| argmax(p)).collect()
    }
    pub fn edge_roles(&self) -> Vec<usize> {
        self.edge.iter().map(|p| argmax(p)).collect()
    }
}

/// Below this the admissible roles' probability mass is renormalised from the logits: in f32 a
/// softmax underflows to exactly 0 for roles 100 nats behind the best one, as on shells far
/// outside the training range.
const MIN_KEPT_MASS: f32 = 1e-20;

/// The probabilities of the admissible roles, renormalised, the others 0; all of them as they are
/// only when no role is admissible. An admissible role always wins over an inadmissible one: when
/// the admissible roles carry (almost) no probability, their softmax is taken again over their
/// `logits` alone (uniform when there are none, or they are not finite).
pub fn admit(p: &[f32], logits: &[f32], ok: &[bool]) -> Vec<f32> {
    if !ok.iter().any(|k| *k) {
        return p.to_vec();
    }
    let kept: f32 = p.iter().zip(ok).filter(|(_, k)| **k).map(|(v, _)| *v).sum();
    if kept >= MIN_KEPT_MASS && kept.is_finite() {
        return p.iter().zip(ok).map(|(v, k)| if *k { v / kept } else { 0.0 }).collect();
    }
    let admissible = |i: usize| ok.get(i).copied().unwrap_or(false);
    let top =
        logits.iter().enumerate().filter(|(i, _)| admissible(*i)).map(|(_, l)| *l).fold(f32::NEG_INFINITY, f32::max);
    let exps: Vec<f32> = (0..ok.len())
        .map(|i| match logits.get(i) {
            Some(l) if admissible(i) && top.is_finite() && l.is_finite() => libm::expf(l - top),
            _ => 0.0,
        })
        .collect();
    let sum: f32 = exps.iter().sum();
    if sum > 0.0 && sum.is_finite() {
        return exps.iter().map(|e| e / sum).collect();
    }
    let n = ok.iter().filter(|k| **k).count() as f32;
    ok.iter().map(|k| if *k { 1.0 / n } else { 0.0 }).collect()
}

pub fn argmax(p: &[f32]) -> usize {
    p.iter().enumerate().fold((0, f32::NEG_INFINITY), |best, (i, &v)| if v > best.1 { (i, v) } else { best }).0
}

fn meta_path(path: &Path) -> PathBuf {
    path.with_extension("json")
}

impl ModelMeta {
    pub fn new(arch: Arch, roles: &RoleTable, training: serde_json::Value) -> ModelMeta {
        ModelMeta {
            format: FORMAT.into(),
            arch_version: ARCH_VERSION,
            arch,
            face_features: FACE_DIM,
            edge_features: EDGE_DIM,
            role_fingerprint: roles.fingerprint().to_string(),
            face_roles: roles.face.iter().map(|r| r.name.clone()).collect(),
            edge_roles: roles.edge.iter().map(|r| r.name.clone()).collect(),
            training,
        }
    }

    /// Check a description against this build and the role table.
    pub fn check(&self, path: &Path, roles: &RoleTable) -> Result<(), ModelError> {
        let meta_err = |message: String| ModelError::Meta { path: path.to_path_buf(), message };
        if self.format != FORMAT {
            return Err(meta_err(format!("format is '{}', expected '{FORMAT}'", self.format)));
        }
        if self.arch_version != ARCH_VERSION {
            return Err(ModelError::Version { path: path.to_path_buf(), found: self.arch_version });
        }
        if self.face_features != FACE_DIM || self.edge_features != EDGE_DIM {
            return Err(meta_err(format!(
                "it reads {} face and {} edge features, this proxybuild computes {FACE_DIM} and {EDGE_DIM}; retrain it",
                self.face_features, self.edge_features
            )));
        }
        let expected = roles.fingerprint().to_string();
        if self.role_fingerprint != expected
            || self.arch.face_roles != roles.face.len()
            || self.arch.edge_roles != roles.edge.len()
        {
            return Err(ModelError::Roles {
                path: path.to_path_buf(),
                found: format!("{} / {}", self.face_roles.join(","), self.edge_roles.join(",")),
                expected: format!(
                    "{} / {}",
                    roles.face.iter().map(|r| r.name.as_str()).collect::<Vec<_>>().join(","),
                    roles.edge.iter().map(|r| r.name.as_str()).collect::<Vec<_>>().join(",")
                ),
            });
        }
        Ok(())
    }
}

impl Model {
    pub fn new(encoder: Encoder, meta: ModelMeta, device: Device, roles: &RoleTable) -> Model {
        let inference = infer::Inference::of(&encoder, meta.arch.hidden, meta.arch.edge_stream);
        Model { meta, encoder, device, inference, roles: roles.clone(), raw: false }
    }

    /// Load `path` (`.bpk`) and its `.json` description.
    pub fn load(path: &Path, roles: &RoleTable, backend: Backend) -> Result<Model, ModelError> {
        let mp = meta_path(path);
        let meta_text = std::fs::read_to_string(&mp).map_err(|source| ModelError::Io { path: mp.clone(), source })?;
        let bytes = std::fs::read(path).map_err(|source| ModelError::Io { path: path.to_path_buf(), source })?;
        Model::from_parts(&meta_text, bytes, path, roles, backend)
    }

    /// The model shipped with proxybuild (`assets/model/encoder.{bpk,json}`, compiled in).
    pub fn shipped(roles: &RoleTable, backend: Backend) -> Result<Model, ModelError> {
        Model::from_parts(SHIPPED_META, SHIPPED_WEIGHTS.to_vec(), Path::new(SHIPPED_NAME), roles, backend)
    }

    fn from_parts(
        meta_text: &str,
        bytes: Vec<u8>,
        path: &Path,
        roles: &RoleTable,
        backend: Backend,
    ) -> Result<Model, ModelError> {
        let meta: ModelMeta = serde_json::from_str(meta_text)
            .map_err(|e| ModelError::Meta { path: meta_path(path), message: e.to_string() })?;
        meta.check(path, roles)?;
        let device = backend.device()?;
        let weights = |message: String| ModelError::Weights { path: path.to_path_buf(), message };
        let record = burn::store::ModuleRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes))
            .map_err(|e| weights(e.to_string()))?;
        // A truncated or foreign file can make the reader panic deep inside; contain that.
        let encoder = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            Encoder::new(meta.arch, &device).try_load_record(record)
        }))
        .map_err(|_| weights("the weights could not be decoded".into()))?
        .map_err(|e| weights(e.to_string()))?;
        let inference = (backend == Backend::Flex)
            .then(|| infer::Inference::of(&encoder, meta.arch.hidden, meta.arch.edge_stream))
            .flatten();
        Ok(Model { meta, encoder, device, inference, roles: roles.clone(), raw: false })
    }

    /// Write `path` (`.bpk`) and its `.json` description.
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let io = |source| ModelError::Io { path: path.to_path_buf(), source };
        let bytes = self
            .encoder
            .clone()
            .into_record()
            .into_bytes()
            .map_err(|e| ModelError::Weights { path: path.to_path_buf(), message: e.to_string() })?;
        let bytes: Vec<u8> = bytes.to_vec();
        crate::io::write_atomic(path, &bytes).map_err(io)?;
        let json = serde_json::to_string_pretty(&self.meta).unwrap_or_default();
        crate::io::write_atomic(&meta_path(path), format!("{json}\n").as_bytes()).map_err(io)
    }

    pub fn encoder(&self) -> &Encoder {
        &self.encoder
    }

    /// Role probabilities for each graph (one forward pass over their union), the face roles
    /// limited by the slope ranges unless `raw`.
    pub fn predict_many(&self, graphs: &[&Graph]) -> Vec<Prediction> {
        let raw = self.predict_many_raw(graphs);
        if self.raw {
            return raw;
        }
        raw.into_iter().zip(graphs).map(|(p, g)| self.admit(p, g)).collect()
    }

    /// The network's own probabilities for each graph, without the slope ranges.
    pub fn predict_many_raw(&self, graphs: &[&Graph]) -> Vec<Prediction> {
        let batch = Batch::new(graphs, None);
        let (logits, le) = match &self.inference {
            Some(inf) => {
                let l = inf.forward(&batch);
                (l.face, l.edge)
            }
            None => self.burn_logits(&batch),
        };
        self.split(graphs, logits, le)
    }

    /// Face and edge logits of `batch` through burn's forward on the model's device (training's
    /// forward; prediction's where no plain forward was made).
    pub fn burn_logits(&self, batch: &Batch) -> (Vec<f32>, Vec<f32>) {
        let db = batch.to_device(&self.device);
        let (lf, le) = self.encoder.forward(&db, self.meta.arch.edge_stream);
        let lf = lf.into_data().try_to_vec::<f32>().unwrap_or_default();
        let le = le.into_data().try_to_vec::<f32>().unwrap_or_default();
        (lf, le)
    }

    /// Per-graph probabilities (and face logits) from the batch's logits.
    pub(crate) fn split(&self, graphs: &[&Graph], logits: Vec<f32>, le: Vec<f32>) -> Vec<Prediction> {
        let (nf, ne) = (self.meta.arch.face_roles, self.meta.arch.edge_roles);
        let pf = infer::softmax_rows(&logits, nf);
        let pe = infer::softmax_rows(&le, ne);
        let mut out = Vec::with_capacity(graphs.len());
        let (mut fo, mut eo) = (0, 0);
        for g in graphs {
            let face = (0..g.x_f.len()).map(|i| pf[(fo + i) * nf..(fo + i + 1) * nf].to_vec()).collect();
            let face_logits = (0..g.x_f.len())
                .map(|i| logits.get((fo + i) * nf..(fo + i + 1) * nf).map(<[f32]>::to_vec).unwrap_or_default())
                .collect();
            let edge = (0..g.x_e.len()).map(|i| pe[(eo + i) * ne..(eo + i + 1) * ne].to_vec()).collect();
            fo += g.x_f.len();
            eo += g.x_e.len();
            out.push(Prediction { face, edge, face_logits });
        }
        out
    }

    /// A raw prediction for `graph` with each face's roles limited by the slope ranges. A face
    /// that lines a face read as an opening (a reveal, [`Graph::reveals`]) also admits the role
    /// table's reveal roles whatever its slope, and never its `not_on_reveal` ones: a recessed
    /// window's sill and soffit and a round window's up-facing slivers are wall, which wall's
    /// slope range alone would turn into floor or roof.
    pub fn admit(&self, mut p: Prediction, graph: &Graph) -> Prediction {
        let mut ok: Vec<Vec<bool>> = graph.faces.iter().map(|m| self.roles.admissible(m.normal)).collect();
        let Prediction { face, face_logits, .. } = &mut p;
        let logits = |i: usize| face_logits.get(i).map_or(&[][..], Vec::as_slice);
        let raw = std::mem::take(face);
        *face = raw.iter().enumerate().map(|(i, probs)| admit(probs, logits(i), &ok[i])).collect();
        let reveal_roles = self.roles.reveal_roles();
        let never_roles = self.roles.not_on_reveal_roles();
        if !reveal_roles.contains(&true) {
            return p;
        }
        // Only a face whose slope rules a reveal role out can change; one no role admits keeps
        // them all, a reveal too.
        let candidate: Vec<bool> =
            ok.iter().map(|k| k.contains(&true) && reveal_roles.iter().zip(k).any(|(r, k)| *r && !*k)).collect();
        if !candidate.contains(&true) {
            return p;
        }
        let opening_roles = self.roles.opening_roles();
        let opening: Vec<bool> = face.iter().map(|q| opening_roles.get(argmax(q)).copied().unwrap_or(false)).collect();
        for (i, reveal) in graph.reveals(&opening, &candidate, crate::roles::REVEAL_DEPTH_M).into_iter().enumerate() {
            if reveal {
                ok[i].iter_mut().zip(&reveal_roles).for_each(|(k, r)| *k |= *r);
                ok[i].iter_mut().zip(&never_roles).for_each(|(k, n)| *k &= !*n);
                face[i] = admit(&raw[i], logits(i), &ok[i]);
            }
        }
        p
    }

    pub fn predict(&self, graph: &Graph) -> Prediction {
        self.predict_many(&[graph]).pop().unwrap_or(Prediction { face: vec![], edge: vec![], face_logits: vec![] })
    }

    /// The network's own probabilities for one graph, without the slope ranges.
    pub fn predict_raw(&self, graph: &Graph) -> Prediction {
        self.predict_many_raw(&[graph]).pop().unwrap_or(Prediction { face: vec![], edge: vec![], face_logits: vec![] })
    }
}

const SHIPPED_NAME: &str = "assets/model/encoder.bpk";
const SHIPPED_META: &str = include_str!("../../assets/model/encoder.json");
const SHIPPED_WEIGHTS: &[u8] = include_bytes!("../../assets/model/encoder.bpk");

#[cfg(test)]
mod tests {
    use super::admit;

    #[test]
    fn admit_renormalises_over_the_admissible_roles() {
        let p = [0.5, 0.3, 0.2];
        let logits = p.map(f32::ln);
        let q = admit(&p, &logits, &[false, true, true]);
        assert!((q[1] - 0.6).abs() < 1e-6 && (q[2] - 0.4).abs() < 1e-6 && q[0] == 0.0, "{q:?}");
        // None admissible: unchanged.
        assert_eq!(admit(&p, &logits, &[false, false, false]), p);
    }

    /// Logits far outside the training range: the softmax gives the inadmissible role 1.0 and
    /// every admissible one exactly 0 in f32; the admissible roles still win, in their own order.
    #[test]
    fn an_admissible_role_wins_even_where_the_softmax_underflowed() {
        let logits = [400.0f32, 10.0, 12.0, -3.0];
        let p = softmax(&logits);
        assert_eq!(p, [1.0, 0.0, 0.0, 0.0], "the case under test: the admissible mass underflows");
        let q = admit(&p, &logits, &[false, true, true, false]);
        assert_eq!(q[0], 0.0);
        assert_eq!(q[3], 0.0);
        assert!(q[2] > q[1] && (q[1] + q[2] - 1.0).abs() < 1e-6, "{q:?}");
        assert!((q[2] - 1.0 / (1.0 + (-2.0f32).exp())).abs() < 1e-6, "{q:?}");
        // Without logits (or with NaN ones) the admissible roles share it evenly.
        assert_eq!(admit(&p, &[], &[false, true, true, false]), [0.0, 0.5, 0.5, 0.0]);
        assert_eq!(admit(&p, &[f32::NAN; 4], &[false, true, true, false]), [0.0, 0.5, 0.5, 0.0]);
    }

    /// A recessed window's horizontal sill and soffit may be wall (the reveal roles), where
    /// the network says so; the same faces beside a face it reads as wall keep their slope's roles.
    #[test]
    fn a_reveal_of_an_opening_admits_wall_at_any_slope() {
        let roles = crate::roles::RoleTable::shipped();
        let model = super::Model::shipped(&roles, super::Backend::Flex).unwrap();
        let graph = crate::graph::build(&crate::graph::tests::wall_with_two_windows());
        let r = |n: &str| roles.face_index(n).unwrap();
        let one_hot = |n: &str| {
            let mut p = vec![0.01; roles.face.len()];
            p[r(n)] = 1.0 - 0.01 * (roles.face.len() - 1) as f32;
            p
        };
        // The network: wall for the wall and the reveals, a flat roof second; window, window.
        let leaning = |first: &str| {
            let mut p = vec![0.0; roles.face.len()];
            p[r(first)] = 0.6;
            p[r("flat_roof")] = 0.3;
            p[r("floor")] = 0.1;
            p
        };
        let prediction = |recessed: &str| super::Prediction {
            face: vec![
                leaning("empty_wall"),
                one_hot(recessed),
                leaning("empty_wall"),
                leaning("empty_wall"),
                leaning("empty_wall"),
                leaning("empty_wall"),
                one_hot("window"),
            ],
            edge: vec![],
            face_logits: vec![],
        };
        let name = |p: &super::Prediction| -> Vec<String> {
            p.face_roles().into_iter().map(|k| roles.face[k].name.clone()).collect()
        };
        let got = name(&model.admit(prediction("window"), &graph));
        assert_eq!(got, ["empty_wall", "window", "empty_wall", "empty_wall", "empty_wall", "empty_wall", "window"]);
        // The recessed face read as wall: no opening there, so the sill and soffit keep their
        // slope's roles (flat roof facing up, floor facing down).
        let got = name(&model.admit(prediction("empty_wall"), &graph));
        assert_eq!(got[2..4], ["flat_roof", "floor"], "{got:?}");
    }

    fn softmax(l: &[f32; 4]) -> [f32; 4] {
        let m = l.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let e = l.map(|x| (x - m).exp());
        let s: f32 = e.iter().sum();
        e.map(|x| x / s)
    }
}

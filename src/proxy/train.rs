//! Training (paper eq. 5, 8, 9): class-balanced focal loss on faces and edges plus λ_s times the
//! structural regulariser, AdamW, batches of disjoint graph unions, seeded shuffling, early
//! stopping on the validation split, checkpoints that resume.

use std::path::Path;
use std::time::Instant;

use burn::optim::{AdamWConfig, GradientsParams};
use burn::prelude::*;
use burn::tensor::activation::{log_softmax, softmax};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::batch::{Batch, DeviceBatch};
use super::data::Sample;
use super::eval::{Scores, evaluate};
use super::model::{Arch, Encoder};
use super::{Backend, Model, ModelError, ModelMeta};
use crate::roles::RoleTable;

#[derive(Debug, Clone, Copy, Serialize)]
pub struct TrainConfig {
    pub hidden: usize,
    pub rounds: usize,
    pub epochs: usize,
    pub batch: usize,
    pub lr: f64,
    pub seed: u64,
    pub edge_stream: bool,
    pub lambda_s: f32,
    pub gamma: f32,
    pub beta: f64,
    /// Epochs without a better validation score before stopping.
    pub patience: usize,
    /// Stop after this many steps in all (for quick runs and tests).
    pub max_steps: Option<usize>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            hidden: 96,
            rounds: 4,
            epochs: 30,
            batch: 16,
            lr: 1e-3,
            seed: 1,
            edge_stream: true,
            lambda_s: 0.5,
            gamma: 2.0,
            beta: 0.999,
            patience: 5,
            max_steps: None,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct EpochStats {
    pub epoch: usize,
    pub mean_loss: f32,
    pub val_face_acc: f64,
    pub val_edge_acc: f64,
    pub val_score: f64,
    pub seconds: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct TrainReport {
    pub steps: usize,
    pub best_epoch: usize,
    pub best_score: f64,
    pub median_step_ms: f64,
    pub history: Vec<EpochStats>,
    /// Loss of each step, in order.
    pub losses: Vec<f32>,
}

/// Effective-number class weights α_c = (1 − β) / (1 − β^{n_c}), scaled to mean 1 over classes.
pub fn class_weights(labels: impl Iterator<Item = i64>, n: usize, beta: f64) -> Vec<f32> {
    let mut counts = vec![0u64; n];
    for y in labels {
        counts[y as usize] += 1;
    }
    let raw: Vec<f64> =
        counts.iter().map(|&c| if c == 0 { 0.0 } else { (1.0 - beta) / (1.0 - beta.powf(c as f64)) }).collect();
    let present = raw.iter().filter(|w| **w > 0.0).count().max(1) as f64;
    let mean = raw.iter().sum::<f64>() / present;
    raw.iter().map(|w| (w / mean.max(1e-300)) as f32).collect()
}

fn focal(logits: Tensor<2>, y: Tensor<1, Int>, alpha: &Tensor<1>, gamma: f32) -> Tensor<1> {
    let [n, _] = logits.dims();
    let p = log_softmax(logits, 1).exp();
    let p_y = p.gather(1, y.clone().unsqueeze_dim::<2>(1)).reshape([n]);
    let a = alpha.clone().select(0, y);
    let w = (p_y.clone().neg() + 1.0).powf_scalar(gamma);
    (a * w * (p_y + 1e-6).log()).mean().neg()
}

/// The structural regulariser: mean over incidences of π_fᵀ C_fe π_e plus mean over adjacencies
/// of π_fᵀ C_ff π_f'.
fn structural(lf: Tensor<2>, le: Tensor<2>, b: &DeviceBatch, c_fe: &Tensor<2>, c_ff: &Tensor<2>) -> Tensor<1> {
    let pf = softmax(lf, 1);
    let pe = softmax(le, 1);
    let dev = pf.device();
    let mut total = Tensor::<1>::zeros([1], &dev);
    if b.inc_f.dims()[0] > 0 {
        let t = (pf.clone().select(0, b.inc_f.clone()).matmul(c_fe.clone()) * pe.select(0, b.inc_e.clone()))
            .sum_dim(1)
            .mean();
        total = total + t;
    }
    if b.adj_a.dims()[0] > 0 {
        let t = (pf.clone().select(0, b.adj_a.clone()).matmul(c_ff.clone()) * pf.select(0, b.adj_b.clone()))
            .sum_dim(1)
            .mean();
        total = total + t;
    }
    total
}

fn matrix(m: &[Vec<f32>], dev: &Device) -> Tensor<2> {
    let (r, c) = (m.len(), m.first().map_or(0, Vec::len));
    Tensor::from_data(TensorData::new(m.iter().flatten().copied().collect::<Vec<f32>>(), [r, c]), dev)
}

/// Where training writes and what it resumes: the best model goes to `out` (with a resumable
/// checkpoint `OUT.ckpt.bpk` beside it after every epoch); `resume` is a checkpoint to go on from.
#[derive(Debug, Clone, Copy)]
pub struct Files<'a> {
    pub out: &'a Path,
    pub resume: Option<&'a Path>,
}

/// Train an encoder on `train`, selecting by `val`, writing and resuming as `files` says.
/// `progress(step, steps_total, loss, last_val)` after each step.
pub fn train(
    train: &[Sample],
    val: &[Sample],
    roles: &RoleTable,
    cfg: TrainConfig,
    Files { out, resume }: Files,
    mut progress: impl FnMut(usize, usize, f32, Option<&Scores>),
) -> Result<(Model, TrainReport), ModelError> {
    let base = Device::flex();
    base.seed(cfg.seed);
    let ad = base.clone().autodiff();
    let arch = Arch {
        hidden: cfg.hidden,
        rounds: cfg.rounds,
        edge_stream: cfg.edge_stream,
        face_roles: roles.face.len(),
        edge_roles: roles.edge.len(),
    };
    let mut start_epoch = 0;
    let mut encoder = Encoder::new(arch, &ad);
    if let Some(ck) = resume {
        let m = Model::load(ck, roles, Backend::Flex)?;
        if m.meta.arch != arch {
            return Err(ModelError::Meta {
                path: ck.to_path_buf(),
                message: format!("checkpoint shape {:?} differs from {:?}", m.meta.arch, arch),
            });
        }
        start_epoch = m.meta.training["epoch"].as_u64().unwrap_or(0) as usize;
        let bytes = m
            .encoder()
            .clone()
            .into_record()
            .into_bytes()
            .map_err(|e| ModelError::Weights { path: ck.to_path_buf(), message: e.to_string() })?;
        let rec = burn::store::ModuleRecord::from_bytes(bytes)
            .map_err(|e| ModelError::Weights { path: ck.to_path_buf(), message: e.to_string() })?;
        encoder = encoder
            .try_load_record(rec)
            .map_err(|e| ModelError::Weights { path: ck.to_path_buf(), message: e.to_string() })?;
    }
    let alpha_f = class_weights(train.iter().flat_map(|s| s.y_f.iter().copied()), roles.face.len(), cfg.beta);
    let alpha_e = class_weights(train.iter().flat_map(|s| s.y_e.iter().copied()), roles.edge.len(), cfg.beta);
    let alpha_f = Tensor::<1>::from_data(TensorData::new(alpha_f, [roles.face.len()]), &ad);
    let alpha_e = Tensor::<1>::from_data(TensorData::new(alpha_e, [roles.edge.len()]), &ad);
    let c_fe = matrix(&roles.c_fe, &ad);
    let c_ff = matrix(&roles.c_ff, &ad);
    let mut opt = AdamWConfig::new().init();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x5EED);
    let steps_per_epoch = train.len().div_ceil(cfg.batch);
    let total = cfg.max_steps.unwrap_or(usize::MAX).min(steps_per_epoch * cfg.epochs.saturating_sub(start_epoch));
    let mut report = TrainReport {
        steps: 0,
        best_epoch: 0,
        best_score: f64::NEG_INFINITY,
        median_step_ms: 0.0,
        history: vec![],
        losses: vec![],
    };
    let mut step_ms = Vec::new();
    let mut since_best = 0;
    let mut last_val: Option<Scores> = None;
    let ckpt = out.with_extension("ckpt.bpk");
    'epochs: for epoch in start_epoch..cfg.epochs {
        let t0 = Instant::now();
        let mut order: Vec<usize> = (0..train.len()).collect();
        order.shuffle(&mut rng);
        let mut losses = Vec::new();
        for chunk in order.chunks(cfg.batch) {
            if report.steps >= total {
                break 'epochs;
            }
            let ts = Instant::now();
            let graphs: Vec<&crate::graph::Graph> = chunk.iter().map(|&i| &train[i].graph).collect();
            let labels: Vec<(&[i64], &[i64])> = chunk.iter().map(|&i| (&train[i].y_f[..], &train[i].y_e[..])).collect();
            let b = Batch::new(&graphs, Some(&labels));
            let db = b.to_device(&ad);
            let yf = Tensor::<1, Int>::from_data(TensorData::new(b.y_f.clone(), [b.n_faces]), &ad);
            let ye = Tensor::<1, Int>::from_data(TensorData::new(b.y_e.clone(), [b.n_edges]), &ad);
            let (lf, le) = encoder.forward(&db, cfg.edge_stream);
            let loss = focal(lf.clone(), yf, &alpha_f, cfg.gamma)
                + focal(le.clone(), ye, &alpha_e, cfg.gamma)
                + structural(lf, le, &db, &c_fe, &c_ff) * cfg.lambda_s;
            let lv =
                loss.clone().into_data().try_to_vec::<f32>().ok().and_then(|v| v.first().copied()).unwrap_or(f32::NAN);
            let grads = GradientsParams::from_grads(loss.backward(), &encoder);
            encoder = opt.step(cfg.lr, encoder, grads);
            report.steps += 1;
            report.losses.push(lv);
            losses.push(lv);
            step_ms.push(ts.elapsed().as_secs_f64() * 1e3);
            progress(report.steps, total, lv, last_val.as_ref());
        }
        // Validate, keep the best, write a checkpoint.
        let meta = |training: serde_json::Value| ModelMeta::new(arch, roles, training);
        let model = Model::new(encoder.valid(), meta(serde_json::Value::Null), base.clone(), roles);
        let scores = evaluate_model(&model, val, roles);
        let score = (scores.face_macro_f1 + scores.edge_macro_f1) / 2.0;
        let mean_loss = losses.iter().sum::<f32>() / losses.len().max(1) as f32;
        report.history.push(EpochStats {
            epoch: epoch + 1,
            mean_loss,
            val_face_acc: scores.face_acc,
            val_edge_acc: scores.edge_acc,
            val_score: score,
            seconds: t0.elapsed().as_secs_f64(),
        });
        let training = serde_json::json!({"epoch": epoch + 1, "config": cfg, "val": {"face_acc": scores.face_acc, "edge_acc": scores.edge_acc, "face_macro_f1": scores.face_macro_f1, "edge_macro_f1": scores.edge_macro_f1}, "train_buildings": train.len()});
        let m = Model::new(encoder.valid(), meta(training.clone()), base.clone(), roles);
        m.save(&ckpt)?;
        if score > report.best_score {
            report.best_score = score;
            report.best_epoch = epoch + 1;
            since_best = 0;
            m.save(out)?;
        } else {
            since_best += 1;
        }
        last_val = Some(scores);
        if since_best >= cfg.patience {
            break;
        }
    }
    if report.best_epoch == 0 {
        // Stopped inside the first epoch (max_steps): keep what we have.
        let training = serde_json::json!({"epoch": 0, "config": cfg, "train_buildings": train.len()});
        Model::new(encoder.valid(), ModelMeta::new(arch, roles, training), base.clone(), roles).save(out)?;
    }
    step_ms.sort_by(f64::total_cmp);
    report.median_step_ms = step_ms.get(step_ms.len() / 2).copied().unwrap_or(0.0);
    let model = Model::load(out, roles, Backend::Flex)?;
    Ok((model, report))
}

/// Scores of the model as it predicts (slope ranges applied) and of the network alone, from
/// one forward pass over the samples in batches of 16.
pub fn evaluate_model_and_raw(model: &Model, samples: &[Sample], roles: &RoleTable) -> (Scores, Scores) {
    let (mut pf, mut rf, mut pe) = (Vec::new(), Vec::new(), Vec::new());
    for chunk in samples.chunks(16) {
        for (raw, s) in
            model.predict_many_raw(&chunk.iter().map(|s| &s.graph).collect::<Vec<_>>()).into_iter().zip(chunk)
        {
            rf.extend(raw.face_roles());
            pe.extend(raw.edge_roles());
            pf.extend(model.admit(raw, &s.graph).face_roles());
        }
    }
    let yf: Vec<usize> = samples.iter().flat_map(|s| s.y_f.iter().map(|&y| y as usize)).collect();
    let ye: Vec<usize> = samples.iter().flat_map(|s| s.y_e.iter().map(|&y| y as usize)).collect();
    (evaluate(&yf, &pf, &ye, &pe, roles), evaluate(&yf, &rf, &ye, &pe, roles))
}

/// Scores of a model on labelled samples as it predicts (without the slope ranges when `raw`).
pub fn evaluate_model(model: &Model, samples: &[Sample], roles: &RoleTable) -> Scores {
    let (admitted, raw) = evaluate_model_and_raw(model, samples, roles);
    if model.raw { raw } else { admitted }
}

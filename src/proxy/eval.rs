//! Scores of role predictions: accuracy, per-role precision / recall / F1, macro-F1 (over the
//! roles present in the ground truth) and confusion matrices (rows: truth, columns: prediction).

use std::collections::BTreeMap;

use serde::Serialize;

use crate::roles::RoleTable;

#[derive(Debug, Clone, Serialize)]
pub struct RoleScore {
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
    pub support: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct Scores {
    pub face_acc: f64,
    pub edge_acc: f64,
    pub face_macro_f1: f64,
    pub edge_macro_f1: f64,
    pub per_role: BTreeMap<String, RoleScore>,
    pub face_confusion: Vec<Vec<usize>>,
    pub edge_confusion: Vec<Vec<usize>>,
    pub faces: usize,
    pub edges: usize,
}

/// Accuracy, per-class scores and macro-F1 of one kind.
fn kind(truth: &[usize], pred: &[usize], n: usize) -> (f64, Vec<RoleScore>, f64, Vec<Vec<usize>>) {
    let mut conf = vec![vec![0usize; n]; n];
    for (&t, &p) in truth.iter().zip(pred) {
        if t < n && p < n {
            conf[t][p] += 1;
        }
    }
    let correct: usize = (0..n).map(|i| conf[i][i]).sum();
    let acc = if truth.is_empty() { 0.0 } else { correct as f64 / truth.len() as f64 };
    let mut scores = Vec::with_capacity(n);
    let mut f1s = Vec::new();
    for (c, row) in conf.iter().enumerate() {
        let tp = row[c] as f64;
        let support: usize = row.iter().sum();
        let predicted: usize = (0..n).map(|r| conf[r][c]).sum();
        let precision = if predicted > 0 { tp / predicted as f64 } else { 0.0 };
        let recall = if support > 0 { tp / support as f64 } else { 0.0 };
        let f1 = if precision + recall > 0.0 { 2.0 * precision * recall / (precision + recall) } else { 0.0 };
        if support > 0 {
            f1s.push(f1);
        }
        scores.push(RoleScore { precision, recall, f1, support });
    }
    let macro_f1 = if f1s.is_empty() { 0.0 } else { f1s.iter().sum::<f64>() / f1s.len() as f64 };
    (acc, scores, macro_f1, conf)
}

pub fn evaluate(yf: &[usize], pf: &[usize], ye: &[usize], pe: &[usize], roles: &RoleTable) -> Scores {
    let (face_acc, fs, face_macro_f1, face_confusion) = kind(yf, pf, roles.face.len());
    let (edge_acc, es, edge_macro_f1, edge_confusion) = kind(ye, pe, roles.edge.len());
    let mut per_role = BTreeMap::new();
    for (r, s) in roles.face.iter().zip(fs).chain(roles.edge.iter().zip(es)) {
        per_role.insert(r.name.clone(), s);
    }
    Scores {
        face_acc,
        edge_acc,
        face_macro_f1,
        edge_macro_f1,
        per_role,
        face_confusion,
        edge_confusion,
        faces: yf.len(),
        edges: ye.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scores_by_hand() {
        let roles = RoleTable::shipped();
        // Faces: 4 walls (one called a window), 2 windows.
        let (yf, pf) = (vec![0, 0, 0, 0, 5, 5], vec![0, 0, 0, 5, 5, 5]);
        let (ye, pe) = (vec![5, 5, 0], vec![5, 5, 5]);
        let s = evaluate(&yf, &pf, &ye, &pe, &roles);
        assert!((s.face_acc - 5.0 / 6.0).abs() < 1e-12);
        let w = &s.per_role["window"];
        assert!((w.precision - 2.0 / 3.0).abs() < 1e-12 && w.recall == 1.0);
        assert_eq!(s.per_role["empty_wall"].recall, 0.75);
        // Macro over present roles only: wall F1 6/7, window F1 0.8.
        assert!((s.face_macro_f1 - (6.0 / 7.0 + 0.8) / 2.0).abs() < 1e-12);
        assert_eq!(s.per_role["pillar"].recall, 0.0);
        assert_eq!(s.edge_confusion[0][5], 1);
    }
}

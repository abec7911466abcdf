//! Openings in parts, as many real LoD3 models draw them (issue 41; the Ingolstadt models in
//! `../shared/data/citygml` draw a window as a frame ring with the glass in its hole, or as
//! frame, sashes and glass): a frame polygon around the opening, with a hole per pane where
//! mullions and transoms divide it, and the panes in those holes, in the frame's plane (the
//! opening itself flush with its wall or recessed behind reveals, as the caller draws it). Every
//! part takes the opening's role: a frame is as much the window as its glass. Round and arched
//! outlines get a frame ring and one pane. (Glass set back behind the frame would need linings,
//! whose top and bottom lie flat, a slope no window role admits: they are left out.)

use glam::{DVec2, DVec3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::labelled::Builder;

/// How one building's openings are drawn in parts.
#[derive(Debug, Clone, Copy)]
pub struct Parts {
    /// Frame width, metres (a real frame is 4–12 cm).
    pub frame: f64,
    /// Most mullions (vertical bars) and transoms (horizontal bars) across one opening.
    pub mullions: usize,
    pub transoms: usize,
}

impl Parts {
    pub fn draw(rng: &mut ChaCha8Rng) -> Parts {
        Parts {
            frame: rng.random_range(0.04..0.12),
            mullions: rng.random_range(0..4),
            transoms: rng.random_range(0..3),
        }
    }
}

/// Draws one opening: its outline `o` (counter-clockwise in the wall's (u, v)) placed in 3D by
/// `place` (in the opening's plane: the wall's, or recessed behind it); in parts when `parts`
/// says so, else as one polygon.
pub fn draw(
    b: &mut Builder,
    rng: &mut ChaCha8Rng,
    o: &[DVec2],
    place: &dyn Fn(DVec2) -> DVec3,
    role: &'static str,
    parts: Option<Parts>,
) {
    let at = |ring: &[DVec2]| -> Vec<DVec3> { ring.iter().map(|c| place(*c)).collect() };
    let (lo, hi) = bounds(o);
    let size = hi - lo;
    let Some(p) = parts.filter(|p| size.min_element() > 4.0 * p.frame + 0.1) else {
        b.face(&at(o), role);
        return;
    };
    let panes: Vec<Vec<DVec2>> = if o.len() == 4 {
        grid(rng, lo + DVec2::splat(p.frame), hi - DVec2::splat(p.frame), p)
    } else {
        // A round head or a round window: one pane, the outline drawn in by the frame.
        let centre = o.iter().copied().sum::<DVec2>() / o.len() as f64;
        vec![o.iter().map(|c| *c + (centre - *c).normalize_or_zero() * p.frame).collect()]
    };
    // The frame: the outline with a hole (wound the other way) per pane.
    let holes: Vec<Vec<DVec3>> = panes.iter().map(|q| q.iter().rev().map(|c| place(*c)).collect()).collect();
    b.face_with_holes(&at(o), &holes, role);
    for q in &panes {
        b.face(&at(q), role);
    }
}

fn bounds(o: &[DVec2]) -> (DVec2, DVec2) {
    o.iter().fold((DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)), |(l, h), c| (l.min(*c), h.max(*c)))
}

/// The panes of a rectangle from `lo` to `hi` (inside the frame), split by up to `p.mullions`
/// vertical and `p.transoms` horizontal bars (as wide as the frame), each pane at least
/// 0.25 m wide and 0.3 m tall; counter-clockwise rectangles.
fn grid(rng: &mut ChaCha8Rng, lo: DVec2, hi: DVec2, p: Parts) -> Vec<Vec<DVec2>> {
    let bar = p.frame * 0.8;
    let split = |rng: &mut ChaCha8Rng, a: f64, b: f64, most: usize, least: f64| -> Vec<(f64, f64)> {
        let fit = (((b - a) + bar) / (least + bar)).floor().max(1.0) as usize;
        let n = 1 + rng.random_range(0..=most).min(fit.saturating_sub(1));
        let w = ((b - a) - bar * (n - 1) as f64) / n as f64;
        (0..n).map(|k| (a + k as f64 * (w + bar), a + k as f64 * (w + bar) + w)).collect()
    };
    let cols = split(rng, lo.x, hi.x, p.mullions, 0.25);
    let rows = split(rng, lo.y, hi.y, p.transoms, 0.3);
    let mut out = Vec::with_capacity(cols.len() * rows.len());
    for (y0, y1) in &rows {
        for (x0, x1) in &cols {
            out.push(vec![DVec2::new(*x0, *y0), DVec2::new(*x1, *y0), DVec2::new(*x1, *y1), DVec2::new(*x0, *y1)]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn panes_fill_the_frame_with_bars_between_and_keep_their_sizes() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let p = Parts { frame: 0.06, mullions: 3, transoms: 2 };
        for _ in 0..50 {
            let (lo, hi) = (DVec2::new(0.06, 0.06), DVec2::new(1.14, 1.54));
            let panes = grid(&mut rng, lo, hi, p);
            assert!(!panes.is_empty() && panes.len() <= 12);
            for q in &panes {
                let (a, c) = (q[0], q[2]);
                assert!(c.x - a.x >= 0.25 - 1e-9 && c.y - a.y >= 0.3 - 1e-9, "{q:?}");
                assert!(a.x >= lo.x - 1e-9 && c.x <= hi.x + 1e-9 && a.y >= lo.y - 1e-9 && c.y <= hi.y + 1e-9);
            }
            // The first pane starts at the frame, the last ends at it.
            let (first, last) = (&panes[0], &panes[panes.len() - 1]);
            assert!((first[0] - lo).length() < 1e-9 && (last[2] - hi).length() < 1e-9);
        }
        // A narrow window takes no mullion it has no room for.
        let narrow = grid(&mut rng, DVec2::ZERO, DVec2::new(0.4, 1.0), p);
        assert!(narrow.iter().all(|q| q[2].x - q[0].x >= 0.25));
    }
}

//! `dst += a · w` for the plain forward ([`super::infer`]): row-major `f32`, `a` a block of
//! rows (faces or edges), `w` a layer's weights.
//!
//! Why our own kernel: every product of the forward is a few hundred rows times a layer of 96
//! outputs. `gemm` computes it transposed, as 64 + 32 outputs in two micro-kernels (the 32-wide one
//! half as efficient), and packs both operands on every call; at this size that left a 460-edge
//! building's forward at about 60% of the machine's FMA peak. Here 96 outputs are six AVX-512
//! registers, four rows at a time (24 accumulators), the weights read straight from their rows.
//! Each output adds its `k` products in order, one fused multiply-add each, so the result does
//! not depend on how the rows are split between threads. Other widths, and CPUs without
//! AVX-512, go to `gemm`.

/// `dst (m × n) += a (m × k) · w (k × n)`, all row-major and contiguous, on the calling thread.
pub fn matmul_acc(dst: &mut [f32], a: &[f32], w: &[f32], m: usize, k: usize, n: usize) {
    assert!(dst.len() == m * n && a.len() == m * k && w.len() == k * n, "matmul shapes");
    if m == 0 || n == 0 || k == 0 {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if n.is_multiple_of(16) && (1..=6).contains(&(n / 16)) && std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512F (checked just above); the shapes were asserted above.
        unsafe {
            match n / 16 {
                1 => avx512::<1>(dst, a, w, m, k),
                2 => avx512::<2>(dst, a, w, m, k),
                3 => avx512::<3>(dst, a, w, m, k),
                4 => avx512::<4>(dst, a, w, m, k),
                5 => avx512::<5>(dst, a, w, m, k),
                _ => avx512::<6>(dst, a, w, m, k),
            }
        }
        return;
    }
    gemm_acc(dst, a, w, m, k, n);
}

/// The same through `gemm`.
fn gemm_acc(dst: &mut [f32], a: &[f32], w: &[f32], m: usize, k: usize, n: usize) {
    // SAFETY: the three buffers hold exactly the m × n, m × k and k × n row-major matrices the
    // strides describe (asserted by the caller), and `dst` does not alias the inputs (it is `&mut`).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            true,
            a.as_ptr(),
            1,
            k as isize,
            w.as_ptr(),
            1,
            n as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        )
    }
}

/// [`matmul_acc`] for `n = 16 V`: blocks of four rows, then single rows.
///
/// # Safety
/// The CPU has AVX-512F; `dst`, `a` and `w` are `m × 16V`, `m × k` and `k × 16V`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn avx512<const V: usize>(dst: &mut [f32], a: &[f32], w: &[f32], m: usize, k: usize) {
    let n = 16 * V;
    let (d, a, w) = (dst.as_mut_ptr(), a.as_ptr(), w.as_ptr());
    let mut r = 0;
    // SAFETY (both loops): rows r..r + R of `dst` and `a` exist (r + R <= m), and `w` has k rows.
    while r + 4 <= m {
        unsafe { rows::<V, 4>(d.add(r * n), a.add(r * k), w, k) };
        r += 4;
    }
    while r < m {
        unsafe { rows::<V, 1>(d.add(r * n), a.add(r * k), w, k) };
        r += 1;
    }
}

/// `R` rows of `dst` (`16V` wide) `+=` the same rows of `a` (`k` wide) times `w`.
///
/// # Safety
/// The CPU has AVX-512F; `d` and `a` point at `R` rows, `w` at `k` rows.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn rows<const V: usize, const R: usize>(d: *mut f32, a: *const f32, w: *const f32, k: usize) {
    use std::arch::x86_64::*;
    let n = 16 * V;
    // SAFETY: every offset stays inside the rows the caller vouches for.
    unsafe {
        let mut acc = [[_mm512_setzero_ps(); V]; R];
        for (r, row) in acc.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = _mm512_loadu_ps(d.add(r * n + j * 16));
            }
        }
        for kk in 0..k {
            let wr = w.add(kk * n);
            let mut wv = [_mm512_setzero_ps(); V];
            for (j, v) in wv.iter_mut().enumerate() {
                *v = _mm512_loadu_ps(wr.add(j * 16));
            }
            for (r, row) in acc.iter_mut().enumerate() {
                let x = _mm512_set1_ps(*a.add(r * k + kk));
                for (v, wj) in row.iter_mut().zip(&wv) {
                    *v = _mm512_fmadd_ps(x, *wj, *v);
                }
            }
        }
        for (r, row) in acc.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                _mm512_storeu_ps(d.add(r * n + j * 16), *v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `dst + a · w` in f64.
    fn naive(dst: &[f32], a: &[f32], w: &[f32], m: usize, k: usize, n: usize) -> Vec<f64> {
        (0..m * n)
            .map(|i| {
                let (r, c) = (i / n, i % n);
                dst[i] as f64 + (0..k).map(|j| a[r * k + j] as f64 * w[j * n + c] as f64).sum::<f64>()
            })
            .collect()
    }

    /// A deterministic pseudo-random matrix in [-1, 1).
    fn filled(len: usize, seed: u32) -> Vec<f32> {
        let mut s = seed.wrapping_mul(2_654_435_761).max(1);
        (0..len)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 17;
                s ^= s << 5;
                (s as f32 / u32::MAX as f32) * 2.0 - 1.0
            })
            .collect()
    }

    #[test]
    fn products_of_every_width_and_ragged_row_counts_are_right() {
        // Widths the AVX-512 kernel takes (16..96) and ones it leaves to gemm (10, 100, 112); row
        // counts with and without a remainder of four; an inner size of one.
        for (m, k, n) in [(7, 13, 96), (8, 112, 96), (1, 1, 16), (5, 300, 48), (9, 40, 80), (6, 20, 10), (3, 7, 112)] {
            let (a, w, d0) = (filled(m * k, 1), filled(k * n, 2), filled(m * n, 3));
            let mut d = d0.clone();
            matmul_acc(&mut d, &a, &w, m, k, n);
            let want = naive(&d0, &a, &w, m, k, n);
            let worst = d.iter().zip(&want).map(|(x, y)| (*x as f64 - y).abs()).fold(0.0, f64::max);
            assert!(worst < 1e-4 * (k as f64).sqrt(), "{m}×{k}×{n}: off by {worst}");
        }
    }

    #[test]
    fn a_row_is_the_same_alone_as_in_a_block() {
        // Threads split the rows anywhere: each row's sums must not depend on its neighbours.
        let (m, k, n) = (11, 50, 96);
        let (a, w) = (filled(m * k, 4), filled(k * n, 5));
        let mut all = vec![0.5f32; m * n];
        matmul_acc(&mut all, &a, &w, m, k, n);
        for r in 0..m {
            let mut one = vec![0.5f32; n];
            matmul_acc(&mut one, &a[r * k..(r + 1) * k], &w, 1, k, n);
            assert_eq!(one, all[r * n..(r + 1) * n], "row {r}");
        }
    }
}

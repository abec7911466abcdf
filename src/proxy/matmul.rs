//! `dst += a · w` for the plain forward ([`super::infer`]): row-major `f32`, `a` a block of
//! rows (faces or edges), `w` a layer's weights.
//!
//! **One result on every CPU.** Every output adds its `k` products in order, starting from what
//! `dst` holds, one fused multiply-add (one rounding) each: `acc = fma(a[r][0], w[0][c], dst[r][c])`,
//! then `acc = fma(a[r][1], w[1][c], acc)`, and so on. That chain is the definition; the kernels
//! below only compute many chains at once. So an output's bits depend on nothing but its own row
//! of `a` and its own column of `w`: not on the rows beside it (threads split the rows anywhere),
//! not on the kernel the CPU picks (AVX-512, AVX2 with FMA, or the portable one, whose
//! `f32::mul_add` is the same correctly rounded operation), not on the machine. `gemm`, used
//! before for CPUs without AVX-512, sums in blocks whose split depends on the matrix's shape, so a
//! row's last bits changed with the rows computed with it (issue 40).
//!
//! Why our own kernels: every product of the forward is a few hundred rows times a layer of 96
//! outputs. `gemm` computes it transposed, as 64 + 32 outputs in two micro-kernels (the 32-wide one
//! half as efficient), and packs both operands on every call. Here a panel of up to 96 outputs is
//! six AVX-512 registers (or 24 outputs in three AVX2 registers), four rows at a time, the weights
//! read straight from their rows.

use std::sync::OnceLock;

/// The code path of [`matmul_acc_with`]. All of them give the same bits; they differ in speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Kernel {
    /// Plain Rust, `f32::mul_add` per product: any CPU (slow where the CPU has no FMA, since the
    /// fused operation is then computed in software).
    Portable,
    /// x86-64 with AVX2 and FMA: eight outputs a register.
    Avx2,
    /// x86-64 with AVX-512F (and AVX2, FMA for the last columns): sixteen outputs a register.
    Avx512,
}

impl Kernel {
    pub const ALL: [Kernel; 3] = [Kernel::Portable, Kernel::Avx2, Kernel::Avx512];

    pub fn name(self) -> &'static str {
        match self {
            Kernel::Portable => "portable",
            Kernel::Avx2 => "avx2",
            Kernel::Avx512 => "avx512",
        }
    }

    pub fn parse(s: &str) -> Option<Kernel> {
        Kernel::ALL.into_iter().find(|k| k.name() == s.trim().to_ascii_lowercase())
    }

    /// Whether this CPU can run it.
    pub fn available(self) -> bool {
        match self {
            Kernel::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => std::arch::is_x86_feature_detected!("avx512f") && Kernel::Avx2.available(),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The fastest kernel this CPU runs.
    pub fn best() -> Kernel {
        Kernel::ALL.into_iter().rev().find(|k| k.available()).unwrap_or(Kernel::Portable)
    }

    /// The kernel this process uses: the fastest the CPU runs, or the one `PROXYBUILD_KERNEL`
    /// names (`portable`, `avx2`, `avx512`; one the CPU lacks gives the best it has below it), to
    /// try the other code paths on one machine. The results are the same bits either way.
    pub fn selected() -> Kernel {
        static SELECTED: OnceLock<Kernel> = OnceLock::new();
        *SELECTED.get_or_init(|| {
            let asked = std::env::var("PROXYBUILD_KERNEL").ok();
            match asked.as_deref().map(|s| (s, Kernel::parse(s))) {
                None => Kernel::best(),
                Some((_, Some(k))) => {
                    Kernel::ALL[..=k as usize].iter().rev().copied().find(|k| k.available()).unwrap_or(Kernel::Portable)
                }
                Some((s, None)) => {
                    tracing::warn!(
                        "PROXYBUILD_KERNEL={s}: not portable, avx2 or avx512; using {}",
                        Kernel::best().name()
                    );
                    Kernel::best()
                }
            }
        })
    }
}

/// `dst (m × n) += a (m × k) · w (k × n)`, all row-major and contiguous, on the calling thread,
/// with `kernel` (one the CPU lacks runs the portable one; [`Kernel::selected`] is the process's).
pub fn matmul_acc_with(kernel: Kernel, dst: &mut [f32], a: &[f32], w: &[f32], (m, k, n): (usize, usize, usize)) {
    assert!(dst.len() == m * n && a.len() == m * k && w.len() == k * n, "matmul shapes");
    if m == 0 || n == 0 || k == 0 {
        return;
    }
    let p = Operands { d: dst.as_mut_ptr(), a: a.as_ptr(), w: w.as_ptr(), m, k, n };
    #[cfg(target_arch = "x86_64")]
    match kernel {
        // SAFETY: the CPU has the features each kernel is compiled for (`available`), and the
        // operands are the m × n, m × k and k × n matrices their lengths were asserted to be.
        Kernel::Avx512 if kernel.available() => return unsafe { x86::avx512(p, 0) },
        Kernel::Avx2 if kernel.available() => return unsafe { x86::avx2(p, 0) },
        _ => {}
    }
    let _ = kernel;
    // SAFETY: as above.
    unsafe { portable(p, 0) }
}

/// The three matrices of one product, as raw pointers (the kernels index them by row and column).
#[derive(Clone, Copy)]
struct Operands {
    d: *mut f32,
    a: *const f32,
    w: *const f32,
    m: usize,
    k: usize,
    n: usize,
}

/// Columns `c0..n` of every row, eight at a time, each output's chain in order.
///
/// # Safety
/// `p` describes valid, non-aliasing `m × n`, `m × k`, `k × n` row-major matrices.
unsafe fn portable(p: Operands, c0: usize) {
    let Operands { d, a, w, m, k, n } = p;
    for r in 0..m {
        let mut c = c0;
        while c < n {
            let width = (n - c).min(8);
            let mut acc = [0f32; 8];
            // SAFETY: row r < m, columns c..c + width <= n, kk < k: inside the matrices.
            unsafe {
                for (j, v) in acc[..width].iter_mut().enumerate() {
                    *v = *d.add(r * n + c + j);
                }
                for kk in 0..k {
                    let x = *a.add(r * k + kk);
                    let wr = w.add(kk * n + c);
                    for (j, v) in acc[..width].iter_mut().enumerate() {
                        *v = x.mul_add(*wr.add(j), *v);
                    }
                }
                for (j, v) in acc[..width].iter().enumerate() {
                    *d.add(r * n + c + j) = *v;
                }
            }
            c += width;
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::Operands;
    use std::arch::x86_64::*;

    /// AVX-512: panels of up to 96 columns (six registers), four rows at a time (24
    /// accumulators), then the last columns (fewer than 16) by [`avx2`].
    ///
    /// # Safety
    /// The CPU has AVX-512F, AVX2 and FMA; `p` as for [`super::portable`].
    #[target_feature(enable = "avx512f,avx2,fma")]
    pub unsafe fn avx512(p: Operands, c0: usize) {
        let mut c = c0;
        while p.n - c >= 16 {
            let v = ((p.n - c) / 16).min(6);
            // SAFETY: columns c..c + 16v lie inside the n columns.
            unsafe {
                match v {
                    1 => panel512::<1>(p, c),
                    2 => panel512::<2>(p, c),
                    3 => panel512::<3>(p, c),
                    4 => panel512::<4>(p, c),
                    5 => panel512::<5>(p, c),
                    _ => panel512::<6>(p, c),
                }
            }
            c += 16 * v;
        }
        if c < p.n {
            // SAFETY: the CPU has AVX2 and FMA (the caller's promise).
            unsafe { avx2(p, c) };
        }
    }

    /// AVX2 with FMA: panels of 24 columns (three registers), then the rest (up to 23 columns)
    /// through copies padded with zeros to whole registers ([`tail256`]); each real output's
    /// chain is the one a full register computes.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; `p` as for [`super::portable`].
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn avx2(p: Operands, c0: usize) {
        let mut c = c0;
        while p.n - c >= 16 {
            // SAFETY: columns c..c + 16 lie inside the n columns.
            unsafe { panel256::<2>(p, c) };
            c += 16;
        }
        // SAFETY: the rest lies inside the matrix; `tail256` reads and writes only its columns.
        unsafe {
            match (p.n - c).div_ceil(8) {
                0 => {}
                1 => tail256::<1>(p, c),
                _ => tail256::<2>(p, c),
            }
        }
    }

    /// Columns `c..n` (at most `8V`): the weights' columns copied once into rows of `8V` padded
    /// with zeros, each block of rows into a padded copy, computed as a whole panel, and the real
    /// columns copied back. (Masked loads and stores would do the same, but are slow on some CPUs
    /// in the inner loop.)
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; `n - c <= 8V`; `p` as for [`super::portable`].
    #[target_feature(enable = "avx2,fma")]
    unsafe fn tail256<const V: usize>(p: Operands, c: usize) {
        let Operands { d, a, w, m, k, n } = p;
        let (width, ld) = (n - c, 8 * V);
        let mut wpad = vec![0f32; k * ld];
        for (kk, row) in wpad.chunks_exact_mut(ld).enumerate() {
            // SAFETY: row kk < k, columns c..n of w.
            row[..width].copy_from_slice(unsafe { std::slice::from_raw_parts(w.add(kk * n + c), width) });
        }
        let rows = 12 / V;
        let mut dpad = [0f32; 96];
        let mut r = 0;
        while r < m {
            let here = (m - r).min(rows);
            dpad.fill(0.0);
            for i in 0..here {
                // SAFETY: row r + i < m, columns c..n of d.
                let src = unsafe { std::slice::from_raw_parts(d.add((r + i) * n + c), width) };
                dpad[i * ld..i * ld + width].copy_from_slice(src);
            }
            // The block as its own product: `here` rows of `a`, the padded weights and outputs.
            // SAFETY: `dpad` holds `here` rows of `ld` (here × ld <= 96), `wpad` k rows of `ld`.
            let q = Operands { d: dpad.as_mut_ptr(), a: unsafe { a.add(r * k) }, w: wpad.as_ptr(), m: here, k, n: ld };
            unsafe { panel256::<V>(q, 0) };
            for i in 0..here {
                // SAFETY: as above.
                let dst = unsafe { std::slice::from_raw_parts_mut(d.add((r + i) * n + c), width) };
                dst.copy_from_slice(&dpad[i * ld..i * ld + width]);
            }
            r += here;
        }
    }

    /// Columns `c..c + 16V` of every row: blocks of four rows, then single rows.
    ///
    /// # Safety
    /// The CPU has AVX-512F; the columns lie inside the matrices `p` describes.
    #[target_feature(enable = "avx512f")]
    unsafe fn panel512<const V: usize>(p: Operands, c: usize) {
        let mut r = 0;
        // SAFETY (both loops): rows r..r + R exist (r + R <= m).
        while r + 4 <= p.m {
            unsafe { rows512::<V, 4>(p, r, c) };
            r += 4;
        }
        while r < p.m {
            unsafe { rows512::<V, 1>(p, r, c) };
            r += 1;
        }
    }

    /// Rows `r0..r0 + R`, columns `c..c + 16V`.
    ///
    /// # Safety
    /// The CPU has AVX-512F; those rows and columns lie inside the matrices.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn rows512<const V: usize, const R: usize>(p: Operands, r0: usize, c: usize) {
        let Operands { d, a, w, k, n, .. } = p;
        // SAFETY: every offset stays inside the rows and columns the caller vouches for.
        unsafe {
            let (d, a) = (d.add(r0 * n + c), a.add(r0 * k));
            let mut acc = [[_mm512_setzero_ps(); V]; R];
            for (r, row) in acc.iter_mut().enumerate() {
                for (j, v) in row.iter_mut().enumerate() {
                    *v = _mm512_loadu_ps(d.add(r * n + j * 16));
                }
            }
            for kk in 0..k {
                let wr = w.add(kk * n + c);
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

    /// Columns `c..c + 8V` of every row: blocks of `12 / V` rows (twelve accumulators, chains
    /// enough to cover the FMA latency however narrow the panel), then single rows.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; the columns lie inside the matrices `p` describes.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn panel256<const V: usize>(p: Operands, c: usize) {
        let mut r = 0;
        // SAFETY (every loop): rows r..r + R exist (r + R <= m).
        unsafe {
            match V {
                1 => {
                    while r + 12 <= p.m {
                        rows256::<V, 12>(p, r, c);
                        r += 12;
                    }
                }
                2 => {
                    while r + 6 <= p.m {
                        rows256::<V, 6>(p, r, c);
                        r += 6;
                    }
                }
                _ => {
                    while r + 4 <= p.m {
                        rows256::<V, 4>(p, r, c);
                        r += 4;
                    }
                }
            }
            while r < p.m {
                rows256::<V, 1>(p, r, c);
                r += 1;
            }
        }
    }

    /// Rows `r0..r0 + R`, columns `c..c + 8V` (R × V at most 12 accumulators, V weight
    /// registers and a broadcast: within the 16 registers AVX2 has).
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; those rows and columns lie inside the matrices.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn rows256<const V: usize, const R: usize>(p: Operands, r0: usize, c: usize) {
        let Operands { d, a, w, k, n, .. } = p;
        // SAFETY: every offset stays inside the rows and columns the caller vouches for.
        unsafe {
            let (d, a) = (d.add(r0 * n + c), a.add(r0 * k));
            let mut acc = [[_mm256_setzero_ps(); V]; R];
            for (r, row) in acc.iter_mut().enumerate() {
                for (j, v) in row.iter_mut().enumerate() {
                    *v = _mm256_loadu_ps(d.add(r * n + j * 8));
                }
            }
            for kk in 0..k {
                let wr = w.add(kk * n + c);
                let mut wv = [_mm256_setzero_ps(); V];
                for (j, v) in wv.iter_mut().enumerate() {
                    *v = _mm256_loadu_ps(wr.add(j * 8));
                }
                for (r, row) in acc.iter_mut().enumerate() {
                    let x = _mm256_set1_ps(*a.add(r * k + kk));
                    for (v, wj) in row.iter_mut().zip(&wv) {
                        *v = _mm256_fmadd_ps(x, *wj, *v);
                    }
                }
            }
            for (r, row) in acc.iter().enumerate() {
                for (j, v) in row.iter().enumerate() {
                    _mm256_storeu_ps(d.add(r * n + j * 8), *v);
                }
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

    /// The definition: each output's chain of fused multiply-adds, in order.
    fn chain(dst: &[f32], a: &[f32], w: &[f32], m: usize, k: usize, n: usize) -> Vec<f32> {
        (0..m * n).map(|i| (0..k).fold(dst[i], |acc, j| a[(i / n) * k + j].mul_add(w[j * n + i % n], acc))).collect()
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

    /// Widths of every panel mix (16..112 for AVX-512, 8-wide panels and scalar columns for AVX2,
    /// the heads' role counts), row counts with and without a remainder of four, an inner size of one.
    const SHAPES: [(usize, usize, usize); 13] = [
        (7, 13, 96),
        (8, 112, 96),
        (1, 1, 16),
        (5, 300, 48),
        (9, 40, 80),
        (6, 20, 10),
        (3, 7, 112),
        (11, 50, 23),
        (4, 96, 7),
        (13, 9, 120),
        (2, 33, 1),
        (29, 17, 12),
        (31, 5, 44),
    ];

    #[test]
    fn products_of_every_width_and_ragged_row_counts_are_right_on_every_kernel() {
        for kernel in Kernel::ALL.into_iter().filter(|k| k.available()) {
            for (m, k, n) in SHAPES {
                let (a, w, d0) = (filled(m * k, 1), filled(k * n, 2), filled(m * n, 3));
                let mut d = d0.clone();
                matmul_acc_with(kernel, &mut d, &a, &w, (m, k, n));
                let want = naive(&d0, &a, &w, m, k, n);
                let worst = d.iter().zip(&want).map(|(x, y)| (*x as f64 - y).abs()).fold(0.0, f64::max);
                assert!(worst < 1e-4 * (k as f64).sqrt(), "{kernel:?} {m}×{k}×{n}: off by {worst}");
            }
        }
    }

    #[test]
    fn every_kernel_gives_the_bits_of_the_definition() {
        // The same bits on every CPU: each kernel this machine has computes exactly the chain of
        // fused multiply-adds, bit for bit (a machine with AVX-512 checks all three).
        let kernels: Vec<Kernel> = Kernel::ALL.into_iter().filter(|k| k.available()).collect();
        assert!(kernels.contains(&Kernel::Portable));
        for (m, k, n) in SHAPES {
            let (a, w, d0) = (filled(m * k, 6), filled(k * n, 7), filled(m * n, 8));
            let want = chain(&d0, &a, &w, m, k, n);
            for &kernel in &kernels {
                let mut d = d0.clone();
                matmul_acc_with(kernel, &mut d, &a, &w, (m, k, n));
                let same = d.iter().zip(&want).all(|(x, y)| x.to_bits() == y.to_bits());
                assert!(same, "{kernel:?} {m}×{k}×{n} differs from the chain of fused multiply-adds");
            }
        }
    }

    #[test]
    fn a_row_is_the_same_alone_as_in_a_block_on_every_kernel() {
        // Threads split the rows anywhere: each row's sums must not depend on its neighbours.
        for kernel in Kernel::ALL.into_iter().filter(|k| k.available()) {
            for n in [96, 23] {
                let (m, k) = (11, 50);
                let (a, w) = (filled(m * k, 4), filled(k * n, 5));
                let mut all = vec![0.5f32; m * n];
                matmul_acc_with(kernel, &mut all, &a, &w, (m, k, n));
                for r in 0..m {
                    let mut one = vec![0.5f32; n];
                    matmul_acc_with(kernel, &mut one, &a[r * k..(r + 1) * k], &w, (1, k, n));
                    assert_eq!(one, all[r * n..(r + 1) * n], "{kernel:?} n = {n}, row {r}");
                }
            }
        }
    }

    #[test]
    fn a_kernel_is_named_and_the_fastest_available_is_chosen() {
        assert_eq!(Kernel::parse(" AVX2 "), Some(Kernel::Avx2));
        assert_eq!(Kernel::parse("sse"), None);
        assert!(Kernel::best().available() && Kernel::selected().available());
        assert!(Kernel::ALL.iter().all(|k| !k.available() || *k <= Kernel::best()), "best is the widest");
    }
}

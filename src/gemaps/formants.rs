//! Formants F1–F5 and their bandwidths from the 20 ms frame: the complex 512-point spectrum is
//! resampled to 11 kHz (openSMILE cSpecResample), fitted by an order-11 autocorrelation LPC, and
//! the roots of openSMILE's sign-flipped polynomial `z^11 − a1·z^10 − … − a11` give the formants
//! (audio-features-spec.md §B.3.6). The roots come from a port of openSMILE's zero solver
//! (balanced companion matrix, shifted Hessenberg QR), and the resampler and LPC recursion run in
//! float32 as in the reference, because this chain amplifies rounding differences.

use realfft::num_complex::Complex;

use super::framing::{LEN20, NFFT20, RATE_HZ};

/// LPC order.
pub const ORDER: usize = 11;
const TARGET_HZ: f64 = 11_000.0;
const MIN_F_HZ: f64 = 50.0;
const MAX_F_HZ: f64 = 5450.0;
/// Formants reported per frame.
pub const N_FORMANTS: usize = 5;

/// Formant frequencies and bandwidths of one frame, ascending; unused entries are 0.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Formants {
    /// Centre frequencies, Hz.
    pub freq_hz: [f64; N_FORMANTS],
    /// Bandwidths, Hz.
    pub bandwidth_hz: [f64; N_FORMANTS],
}

/// Cosine/sine tables of the band-limited resampler, bin-major (`[m·n_out + i]`).
pub struct FormantAnalyzer {
    n_out: usize,
    n_bins: usize,
    cos: Vec<f32>,
    sin: Vec<f32>,
    fs_out: f64,
}

/// Buffers of one analysis.
pub struct FormantScratch {
    y: Vec<f32>,
}

impl FormantAnalyzer {
    /// Builds the resampling tables for 16 kHz → 11 kHz.
    pub fn new() -> Self {
        let ratio = TARGET_HZ / RATE_HZ;
        let nfft = NFFT20 as f64;
        let frame_over_fft = LEN20 as f64 / NFFT20 as f64;
        let n_out = (nfft * ratio * frame_over_fft).round() as usize;
        let new_ratio = n_out as f64 / (nfft * frame_over_fft);
        let nd = nfft * new_ratio;
        let mut k_max = NFFT20.min(n_out);
        if k_max % 2 == 1 {
            k_max -= 1;
        }
        let n_bins = k_max / 2;
        let mut cos = vec![0.0; n_out * n_bins];
        let mut sin = vec![0.0; n_out * n_bins];
        for m in 1..n_bins {
            for i in 0..n_out {
                let w = 2.0 * std::f64::consts::PI * (m * i) as f64 / nd;
                cos[m * n_out + i] = w.cos() as f32;
                sin[m * n_out + i] = w.sin() as f32;
            }
        }
        Self {
            n_out,
            n_bins,
            cos,
            sin,
            fs_out: RATE_HZ * new_ratio,
        }
    }

    /// How many low bins of a frame's spectrum [`frame`](Self::frame) reads.
    pub fn bins(&self) -> usize {
        self.n_bins
    }

    /// Buffers for one analysis.
    pub fn scratch(&self) -> FormantScratch {
        FormantScratch {
            y: vec![0.0; self.n_out],
        }
    }

    /// Formants of one frame from its complex spectrum (standard e^{−jωn} sign, 257 bins).
    pub fn frame(&self, spec: &[Complex<f64>], s: &mut FormantScratch) -> Formants {
        // y[i] = (Re X0 + Σ_{m=1}^{kMax/2−1} (Re X_m cos 2πmi/nd − Im X_m sin 2πmi/nd)) / (Nfft/2),
        // then autocorrelation and Levinson recursion, all in float32 and in openSMILE's
        // operation order: the LPC normal equations of this band-limited signal are badly
        // conditioned, so the reference's float32 rounding shows in its formants and is mirrored
        // here (an FFT resampler in double precision measurably lowers the agreement). Every
        // output sample accumulates its terms in the reference's order; the loop runs across
        // output samples so that it vectorises without changing any sample's arithmetic.
        let y = &mut s.y;
        resample(y, &spec[..self.n_bins], &self.cos, &self.sin);
        let half = (NFFT20 / 2) as f32;
        for v in y.iter_mut() {
            *v /= half;
        }
        let lpc = lpc_f32(&s.y);
        // openSMILE's polynomial, ascending powers: −a11, …, −a1, 1 (z^11 − a1·z^10 − … − a11).
        let mut poly = [0.0f64; ORDER + 1];
        for i in 0..ORDER {
            poly[i] = -(lpc[ORDER - 1 - i] as f64);
        }
        poly[ORDER] = 1.0;
        let mut formants = Formants::default();
        let Some(roots) = poly_roots::<ORDER>(&poly) else {
            return formants;
        };
        let mut n = 0;
        for &(re, im) in &roots {
            if im < 0.0 || n >= N_FORMANTS {
                continue;
            }
            let mag = (re * re + im * im).sqrt();
            let (re, im, mag) = if mag > 1.0 {
                (re / (mag * mag), im / (mag * mag), 1.0 / mag)
            } else {
                (re, im, mag)
            };
            let f = im.atan2(re).abs() * self.fs_out / (2.0 * std::f64::consts::PI);
            if (MIN_F_HZ..=MAX_F_HZ).contains(&f) {
                formants.freq_hz[n] = f;
                formants.bandwidth_hz[n] = -mag.ln() * self.fs_out / std::f64::consts::PI;
                n += 1;
            }
        }
        // Selection sort over the found formants, as the reference does.
        for i in 0..n {
            for j in i + 1..n {
                if formants.freq_hz[j] < formants.freq_hz[i] {
                    formants.freq_hz.swap(i, j);
                    formants.bandwidth_hz.swap(i, j);
                }
            }
        }
        formants
    }
}

impl Default for FormantAnalyzer {
    fn default() -> Self {
        Self::new()
    }
}

/// The band-limited resampling of [`FormantAnalyzer::frame`]: `y[i] = Re X0 + Σ_m (Re X_m ·
/// cos[m][i] − Im X_m · sin[m][i])`, in AVX registers when the CPU has it. Both paths compile
/// the same loop (separate multiply and add, no fused multiply-add), so they give the same bits.
fn resample(y: &mut [f32], spec: &[Complex<f64>], cos: &[f32], sin: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: `resample_avx` only needs AVX, which the CPU was just found to have.
        #[allow(unsafe_code)]
        unsafe {
            resample_avx(y, spec, cos, sin);
        }
        return;
    }
    resample_portable(y, spec, cos, sin);
}

/// [`resample`] compiled for AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn resample_avx(y: &mut [f32], spec: &[Complex<f64>], cos: &[f32], sin: &[f32]) {
    resample_portable(y, spec, cos, sin);
}

/// [`resample`] for any CPU; inlined into [`resample_avx`] to be compiled again there.
#[inline(always)]
fn resample_portable(y: &mut [f32], spec: &[Complex<f64>], cos: &[f32], sin: &[f32]) {
    let n_out = y.len();
    y.fill(spec[0].re as f32);
    for (m, bin) in spec.iter().enumerate().skip(1) {
        let re = bin.re as f32;
        // openSMILE's FFT stores the imaginary part with the opposite sign.
        let im = -(bin.im as f32);
        let cos = &cos[m * n_out..(m + 1) * n_out];
        let sin = &sin[m * n_out..(m + 1) * n_out];
        for ((acc, &c), &sn) in y.iter_mut().zip(cos).zip(sin) {
            *acc += re * c;
            *acc += im * sn;
        }
    }
}

/// Autocorrelation LPC by Levinson–Durbin in float32, as openSMILE's `smileDsp_autoCorr` and
/// `smileDsp_calcLpcAcf` compute it: `[a1, …, a11]` of A(z) = 1 + Σ a_k z^−k, all zero when the
/// frame has no energy.
fn lpc_f32(y: &[f32]) -> [f32; ORDER] {
    // Each lag accumulates y[i]·y[i − lag] for ascending i, as the reference does; the lags run
    // side by side so that their independent sums overlap in the pipeline.
    let mut r = [0.0f32; ORDER + 1];
    let head = y.len().min(ORDER);
    for i in 0..head {
        for lag in 0..=i {
            r[lag] += y[i] * y[i - lag];
        }
    }
    // From sample ORDER on every lag takes a term: a fixed-width body the compiler unrolls.
    for w in y.windows(ORDER + 1) {
        let yi = w[ORDER];
        for (lag, acc) in r.iter_mut().enumerate() {
            *acc += yi * w[ORDER - lag];
        }
    }
    let mut a = [0.0f32; ORDER];
    if r[0] == 0.0 || !r[0].is_finite() {
        return a;
    }
    let mut e = r[0];
    for m in 1..=ORDER {
        let mut sum = r[m];
        for i in 1..m {
            sum += a[i - 1] * r[m - i];
        }
        let k = (-1.0 / e) * sum;
        a[m - 1] = k;
        for i in 1..=m / 2 {
            let x = a[i - 1];
            a[i - 1] += k * a[m - i - 1];
            if i < m / 2 || m % 2 == 1 {
                a[m - i - 1] += k * x;
            }
        }
        e *= 1.0 - k * k;
        if e == 0.0 {
            for v in a.iter_mut().skip(m) {
                *v = 0.0;
            }
            break;
        }
    }
    if a.iter().all(|v| v.is_finite()) {
        a
    } else {
        [0.0; ORDER]
    }
}

/// Roots (re, im) of the polynomial Σ c[i]·z^i of degree N = c.len() − 1, by openSMILE's zero
/// solver (a port of GSL's `gsl_poly_complex_solve`): the companion matrix with the normalised
/// coefficients in its last column, companion balancing, then Francis double-shift QR with
/// exceptional shifts every 10 iterations. Mirroring its exact operations matters because the
/// formant LPC polynomials are nearly degenerate, where root pairs can split either way.
/// `None` if the leading coefficient is 0 or QR does not converge in 70 iterations.
pub fn poly_roots<const N: usize>(c: &[f64]) -> Option<[(f64, f64); N]> {
    if c.len() != N + 1 || c[N] == 0.0 || c.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut m = [[0.0f64; N]; N];
    for i in 1..N {
        m[i][i - 1] = 1.0;
    }
    for i in 0..N {
        m[i][N - 1] = -c[i] / c[N];
    }
    balance_companion(&mut m);
    qr_companion(&mut m)
}

fn balance_companion<const N: usize>(m: &mut [[f64; N]; N]) {
    const RADIX: f64 = 2.0;
    const RADIX2: f64 = RADIX * RADIX;
    let n = N;
    let mut converged = false;
    while !converged {
        converged = true;
        for i in 0..n {
            let mut col = if i != n - 1 {
                m[i + 1][i].abs()
            } else {
                (0..n - 1).map(|j| m[j][n - 1].abs()).sum()
            };
            let row = if i == 0 {
                m[0][n - 1].abs()
            } else if i == n - 1 {
                m[i][i - 1].abs()
            } else {
                m[i][i - 1].abs() + m[i][n - 1].abs()
            };
            if col == 0.0 || row == 0.0 {
                continue;
            }
            let mut f = 1.0;
            let g = row / RADIX;
            let sum = col + row;
            while col < g {
                f *= RADIX;
                col *= RADIX2;
            }
            let g = row * RADIX;
            while col > g {
                f /= RADIX;
                col /= RADIX2;
            }
            if row + col < 0.95 * sum * f {
                converged = false;
                let g = 1.0 / f;
                if i == 0 {
                    m[0][n - 1] *= g;
                } else {
                    m[i][i - 1] *= g;
                    m[i][n - 1] *= g;
                }
                if i == n - 1 {
                    for row in m.iter_mut() {
                        row[i] *= f;
                    }
                } else {
                    m[i + 1][i] *= f;
                }
            }
        }
    }
}

/// zerosolveQRhelper with its 1-based indices kept (`h(i, j)` = `m[i − 1][j − 1]`).
fn qr_companion<const N: usize>(m: &mut [[f64; N]; N]) -> Option<[(f64, f64); N]> {
    const EPS: f64 = f64::EPSILON;
    let mut roots = [(0.0f64, 0.0f64); N];
    let mut n = N;
    let mut iterations = 0;
    let (mut x, mut y, mut z);
    let (mut p, mut q, mut r);
    let (mut w, mut s);
    let mut t = 0.0f64;
    macro_rules! h {
        ($i:expr, $j:expr) => {
            m[$i - 1][$j - 1]
        };
    }
    if n == 0 {
        return Some(roots);
    }
    loop {
        let mut e = n;
        while e >= 2 {
            let a1 = h!(e, e - 1).abs();
            let a2 = h!(e - 1, e - 1).abs();
            let a3 = h!(e, e).abs();
            if a1 <= EPS * (a2 + a3) {
                break;
            }
            e -= 1;
        }
        x = h!(n, n);
        if e == n {
            roots[n - 1] = (x + t, 0.0);
            n -= 1;
            if n == 0 {
                break;
            }
            iterations = 0;
            continue;
        }
        y = h!(n - 1, n - 1);
        w = h!(n - 1, n) * h!(n, n - 1);
        if e == n - 1 {
            p = (y - x) / 2.0;
            q = p * p + w;
            y = q.abs().sqrt();
            x += t;
            if q > 0.0 {
                if p < 0.0 {
                    y = -y;
                }
                y += p;
                roots[n - 1] = (x - w / y, 0.0);
                roots[n - 2] = (x + y, 0.0);
            } else {
                roots[n - 1] = (x + p, -y);
                roots[n - 2] = (x + p, y);
            }
            n -= 2;
            if n == 0 {
                break;
            }
            iterations = 0;
            continue;
        }
        if iterations == 70 {
            return None;
        }
        if iterations % 10 == 0 && iterations > 0 {
            t += x;
            for i in 1..=n {
                h!(i, i) -= x;
            }
            s = h!(n, n - 1).abs() + h!(n - 1, n - 2).abs();
            y = 0.75 * s;
            x = y;
            w = -0.4375 * s * s;
        }
        iterations += 1;
        let mut mm = n - 2;
        loop {
            z = h!(mm, mm);
            r = x - z;
            s = y - z;
            p = h!(mm, mm + 1) + (r * s - w) / h!(mm + 1, mm);
            q = h!(mm + 1, mm + 1) - z - r - s;
            r = h!(mm + 2, mm + 1);
            s = p.abs() + q.abs() + r.abs();
            p /= s;
            q /= s;
            r /= s;
            if mm == e {
                break;
            }
            let a1 = h!(mm, mm - 1).abs();
            let a2 = h!(mm - 1, mm - 1).abs();
            let a3 = h!(mm + 1, mm + 1).abs();
            if a1 * (q.abs() + r.abs()) <= EPS * p.abs() * (a2 + a3) {
                break;
            }
            mm -= 1;
        }
        for i in mm + 2..=n {
            h!(i, i - 2) = 0.0;
        }
        for i in mm + 3..=n {
            h!(i, i - 3) = 0.0;
        }
        for k in mm..n {
            let not_last = k != n - 1;
            if k != mm {
                p = h!(k, k - 1);
                q = h!(k + 1, k - 1);
                r = if not_last { h!(k + 2, k - 1) } else { 0.0 };
                x = p.abs() + q.abs() + r.abs();
                if x == 0.0 {
                    continue;
                }
                p /= x;
                q /= x;
                r /= x;
            }
            s = (p * p + q * q + r * r).sqrt();
            if p < 0.0 {
                s = -s;
            }
            if k != mm {
                h!(k, k - 1) = -s * x;
            } else if e != mm {
                h!(k, k - 1) *= -1.0;
            }
            p += s;
            z = r / s;
            y = q / s;
            x = p / s;
            r /= p;
            q /= p;
            // The reflection on rows k, k + 1 (and k + 2), columns k..=n, then on columns k,
            // k + 1 (and k + 2) of rows e..=jmax: the same operations as element-wise indexing,
            // over slices so that the row loop needs no bounds checks and vectorises.
            let (upper, lower) = m.split_at_mut(k);
            let row_k = &mut upper[k - 1][k - 1..n];
            let (row_k1, lower) = lower.split_at_mut(1);
            let row_k1 = &mut row_k1[0][k - 1..n];
            if not_last {
                let row_k2 = &mut lower[0][k - 1..n];
                for ((a, b), c) in row_k.iter_mut().zip(row_k1).zip(row_k2) {
                    let p = *a + q * *b + r * *c;
                    *c -= p * z;
                    *b -= p * y;
                    *a -= p * x;
                }
            } else {
                for (a, b) in row_k.iter_mut().zip(row_k1) {
                    let p = *a + q * *b;
                    *b -= p * y;
                    *a -= p * x;
                }
            }
            let jmax = if k + 3 < n { k + 3 } else { n };
            for row in &mut m[e - 1..jmax] {
                if not_last {
                    if let [a, b, c, ..] = &mut row[k - 1..] {
                        let p = x * *a + y * *b + z * *c;
                        *c -= p * r;
                        *b -= p * q;
                        *a -= p;
                    }
                } else if let [a, b, ..] = &mut row[k - 1..] {
                    let p = x * *a + y * *b;
                    *b -= p * q;
                    *a -= p;
                }
            }
        }
    }
    if roots.iter().all(|(a, b)| a.is_finite() && b.is_finite()) {
        Some(roots)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sorted(mut r: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
        r.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        r
    }

    #[test]
    fn roots_of_a_quartic_with_real_and_complex_roots_are_found() {
        // (z − 2)(z + 0.5)(z² − 1.2 z + 1): roots 2, −0.5, 0.6 ± 0.8i. Ascending coefficients.
        let p1 = [-1.0, -1.5, 1.0];
        let p2 = [1.0, -1.2, 1.0];
        let mut c = [0.0; 5];
        for (i, a) in p1.iter().enumerate() {
            for (j, b) in p2.iter().enumerate() {
                c[i + j] += a * b;
            }
        }
        let roots = sorted(poly_roots::<4>(&c).unwrap().to_vec());
        let want = [(-0.5, 0.0), (0.6, -0.8), (0.6, 0.8), (2.0, 0.0)];
        for (g, w) in roots.iter().zip(&want) {
            assert!(
                (g.0 - w.0).abs() < 1e-9 && (g.1 - w.1).abs() < 1e-9,
                "{roots:?}"
            );
        }
    }

    #[test]
    fn roots_of_an_eleventh_order_polynomial_match_their_construction() {
        // Roots at radius 0.9 and angles k·0.5 rad (k = 1..5) in conjugate pairs, plus z = 0.3.
        let mut desc = vec![1.0, -0.3];
        for k in 1..=5 {
            let re = 0.9 * (0.5 * k as f64).cos();
            let q = [1.0, -2.0 * re, 0.81];
            let mut next = vec![0.0; desc.len() + 2];
            for (i, a) in desc.iter().enumerate() {
                for (j, b) in q.iter().enumerate() {
                    next[i + j] += a * b;
                }
            }
            desc = next;
        }
        let asc: Vec<f64> = desc.iter().rev().copied().collect();
        let roots = poly_roots::<11>(&asc).unwrap();
        let mut angles: Vec<f64> = roots
            .iter()
            .filter(|r| r.1 > 1e-6)
            .map(|r| r.1.atan2(r.0))
            .collect();
        angles.sort_by(f64::total_cmp);
        assert_eq!(angles.len(), 5);
        for (k, a) in angles.iter().enumerate() {
            assert!((a - 0.5 * (k + 1) as f64).abs() < 1e-7, "{angles:?}");
        }
        assert!(roots.iter().any(|r| (r.0 - 0.3).abs() < 1e-9 && r.1 == 0.0));
    }

    #[test]
    fn a_zero_leading_coefficient_has_no_roots() {
        assert!(poly_roots::<2>(&[1.0, 2.0, 0.0]).is_none());
    }

    #[test]
    fn lpc_of_an_all_pole_impulse_response_recovers_its_coefficients() {
        // The autocorrelation of y[n] = 1.3 y[n−1] − 0.8 y[n−2] + δ[n] obeys the Yule–Walker
        // equations, so order-11 LPC finds a1 = −1.3, a2 = 0.8 and (near) zeros above.
        let mut y = vec![0.0f32; 220];
        y[0] = 1.0;
        y[1] = 1.3;
        for n in 2..y.len() {
            y[n] = 1.3 * y[n - 1] - 0.8 * y[n - 2];
        }
        let a = lpc_f32(&y);
        assert!(
            (a[0] + 1.3).abs() < 1e-4 && (a[1] - 0.8).abs() < 1e-4,
            "{a:?}"
        );
        assert!(a[2..].iter().all(|v| v.abs() < 1e-4), "{a:?}");
    }

    #[test]
    fn the_avx_resampler_gives_the_portable_bits() {
        #[cfg(target_arch = "x86_64")]
        if !std::arch::is_x86_feature_detected!("avx") {
            eprintln!("skipped: this CPU has no AVX, so both paths are the portable one");
            return;
        }
        let analyzer = FormantAnalyzer::new();
        let spec: Vec<Complex<f64>> = (0..analyzer.n_bins)
            .map(|m| Complex::new((m as f64 * 0.37).sin() * 3.0, (m as f64 * 1.3).cos()))
            .collect();
        let mut portable = vec![0.0f32; analyzer.n_out];
        resample_portable(&mut portable, &spec, &analyzer.cos, &analyzer.sin);
        let mut dispatched = vec![0.0f32; analyzer.n_out];
        resample(&mut dispatched, &spec, &analyzer.cos, &analyzer.sin);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&portable), bits(&dispatched));
    }

    #[test]
    fn silent_frame_has_no_formants() {
        let fa = FormantAnalyzer::new();
        let mut s = fa.scratch();
        let spec = vec![Complex::new(0.0, 0.0); NFFT20 / 2 + 1];
        assert_eq!(fa.frame(&spec, &mut s), Formants::default());
    }
}

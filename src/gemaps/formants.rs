//! Formants F1–F5 and their bandwidths from the 20 ms frame: the complex 512-point spectrum is
//! resampled to 11 kHz (openSMILE cSpecResample), fitted by an order-11 autocorrelation LPC, and
//! the roots of openSMILE's sign-flipped polynomial `z^11 − a1·z^10 − … − a11` give the formants
//! (audio-features-spec.md §B.3.6). The roots come from the eigenvalues of the balanced companion
//! matrix by shifted Hessenberg QR, the method openSMILE's zero solver uses.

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

/// Cosine/sine tables of the band-limited resampler.
pub struct FormantAnalyzer {
    n_out: usize,
    n_bins: usize,
    cos: Vec<f64>,
    sin: Vec<f64>,
    fs_out: f64,
}

/// Buffers of one analysis.
pub struct FormantScratch {
    y: Vec<f64>,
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
        for i in 0..n_out {
            for m in 1..n_bins {
                let w = 2.0 * std::f64::consts::PI * (m * i) as f64 / nd;
                cos[i * n_bins + m] = w.cos();
                sin[i * n_bins + m] = w.sin();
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

    /// Buffers for one analysis.
    pub fn scratch(&self) -> FormantScratch {
        FormantScratch {
            y: vec![0.0; self.n_out],
        }
    }

    /// Formants of one frame from its complex spectrum (standard e^{−jωn} sign, 257 bins).
    pub fn frame(&self, spec: &[Complex<f64>], s: &mut FormantScratch) -> Formants {
        let half = (NFFT20 / 2) as f64;
        for (i, y) in s.y.iter_mut().enumerate() {
            let mut acc = spec[0].re;
            let row = i * self.n_bins;
            for m in 1..self.n_bins {
                acc += spec[m].re * self.cos[row + m] - spec[m].im * self.sin[row + m];
            }
            *y = acc / half;
        }
        let a = lpc(&s.y);
        // openSMILE's polynomial z^11 − a1 z^10 − … − a11: its companion matrix has first row a.
        let mut m = [[0.0f64; ORDER]; ORDER];
        m[0][..ORDER].copy_from_slice(&a[1..=ORDER]);
        for i in 1..ORDER {
            m[i][i - 1] = 1.0;
        }
        let mut formants = Formants::default();
        let Some(roots) = eigenvalues(&mut m) else {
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

/// Autocorrelation LPC by Levinson–Durbin: `[1, a1, …, a11]` of A(z) = 1 + Σ a_k z^−k; all zero
/// after the leading 1 when the frame has no energy.
fn lpc(y: &[f64]) -> [f64; ORDER + 1] {
    let mut r = [0.0f64; ORDER + 1];
    for (l, rl) in r.iter_mut().enumerate() {
        *rl = y.iter().skip(l).zip(y).map(|(a, b)| a * b).sum();
    }
    let mut a = [0.0f64; ORDER + 1];
    a[0] = 1.0;
    let mut e = r[0];
    if e <= 0.0 || !e.is_finite() {
        return a;
    }
    let mut prev = a;
    for i in 1..=ORDER {
        let acc: f64 = r[i] + (1..i).map(|j| prev[j] * r[i - j]).sum::<f64>();
        let k = -acc / e;
        for j in 1..i {
            a[j] = prev[j] + k * prev[i - j];
        }
        a[i] = k;
        e *= 1.0 - k * k;
        prev = a;
        if e <= 0.0 {
            break;
        }
    }
    a
}

/// Eigenvalues (re, im) of a real square matrix: balancing, then Francis double-shift QR of
/// the upper Hessenberg form (the companion matrix already is one). `None` if QR does not
/// converge within 30 iterations per eigenvalue.
pub fn eigenvalues<const N: usize>(a: &mut [[f64; N]; N]) -> Option<[(f64, f64); N]> {
    balance(a);
    hqr(a)
}

fn balance<const N: usize>(a: &mut [[f64; N]; N]) {
    const RADIX: f64 = 2.0;
    let sqrdx = RADIX * RADIX;
    let mut done = false;
    while !done {
        done = true;
        for i in 0..N {
            let (mut r, mut c) = (0.0f64, 0.0f64);
            for j in 0..N {
                if j != i {
                    c += a[j][i].abs();
                    r += a[i][j].abs();
                }
            }
            if c != 0.0 && r != 0.0 {
                let mut g = r / RADIX;
                let mut f = 1.0;
                let s = c + r;
                while c < g {
                    f *= RADIX;
                    c *= sqrdx;
                }
                g = r * RADIX;
                while c > g {
                    f /= RADIX;
                    c /= sqrdx;
                }
                if (c + r) / f < 0.95 * s {
                    done = false;
                    let g = 1.0 / f;
                    for j in 0..N {
                        a[i][j] *= g;
                    }
                    for row in a.iter_mut() {
                        row[i] *= f;
                    }
                }
            }
        }
    }
}

fn hqr<const N: usize>(a: &mut [[f64; N]; N]) -> Option<[(f64, f64); N]> {
    let mut wr = [0.0f64; N];
    let mut wi = [0.0f64; N];
    let mut anorm = 0.0;
    for i in 0..N {
        for j in i.saturating_sub(1)..N {
            anorm += a[i][j].abs();
        }
    }
    if !anorm.is_finite() {
        return None;
    }
    let sign = |a: f64, b: f64| if b >= 0.0 { a.abs() } else { -a.abs() };
    let mut nn = N as isize - 1;
    let mut t = 0.0;
    let (mut p, mut q, mut r);
    while nn >= 0 {
        let mut its = 0;
        loop {
            let n = nn as usize;
            let mut l = n;
            while l >= 1 {
                let mut s = a[l - 1][l - 1].abs() + a[l][l].abs();
                if s == 0.0 {
                    s = anorm;
                }
                if a[l][l - 1].abs() + s == s {
                    a[l][l - 1] = 0.0;
                    break;
                }
                l -= 1;
            }
            let mut x = a[n][n];
            if l == n {
                wr[n] = x + t;
                wi[n] = 0.0;
                nn -= 1;
            } else {
                let mut y = a[n - 1][n - 1];
                let mut w = a[n][n - 1] * a[n - 1][n];
                if l == n - 1 {
                    p = 0.5 * (y - x);
                    q = p * p + w;
                    let mut z = q.abs().sqrt();
                    x += t;
                    if q >= 0.0 {
                        z = p + sign(z, p);
                        wr[n - 1] = x + z;
                        wr[n] = x + z;
                        if z != 0.0 {
                            wr[n] = x - w / z;
                        }
                        wi[n - 1] = 0.0;
                        wi[n] = 0.0;
                    } else {
                        wr[n - 1] = x + p;
                        wr[n] = x + p;
                        wi[n - 1] = -z;
                        wi[n] = z;
                    }
                    nn -= 2;
                } else {
                    if its == 30 {
                        return None;
                    }
                    if its == 10 || its == 20 {
                        t += x;
                        for i in 0..=n {
                            a[i][i] -= x;
                        }
                        let s = a[n][n - 1].abs() + a[n - 1][n - 2].abs();
                        x = 0.75 * s;
                        y = x;
                        w = -0.4375 * s * s;
                    }
                    its += 1;
                    let mut m = n - 2;
                    let mut z;
                    loop {
                        z = a[m][m];
                        r = x - z;
                        let s = y - z;
                        p = (r * s - w) / a[m + 1][m] + a[m][m + 1];
                        q = a[m + 1][m + 1] - z - r - s;
                        r = a[m + 2][m + 1];
                        let s = p.abs() + q.abs() + r.abs();
                        p /= s;
                        q /= s;
                        r /= s;
                        if m == l {
                            break;
                        }
                        let u = a[m][m - 1].abs() * (q.abs() + r.abs());
                        let v = p.abs() * (a[m - 1][m - 1].abs() + z.abs() + a[m + 1][m + 1].abs());
                        if u + v == v {
                            break;
                        }
                        m -= 1;
                    }
                    for i in m + 2..=n {
                        a[i][i - 2] = 0.0;
                        if i != m + 2 {
                            a[i][i - 3] = 0.0;
                        }
                    }
                    let mut k = m;
                    while k < n {
                        if k != m {
                            p = a[k][k - 1];
                            q = a[k + 1][k - 1];
                            r = 0.0;
                            if k != n - 1 {
                                r = a[k + 2][k - 1];
                            }
                            x = p.abs() + q.abs() + r.abs();
                            if x != 0.0 {
                                p /= x;
                                q /= x;
                                r /= x;
                            }
                        }
                        let s = sign((p * p + q * q + r * r).sqrt(), p);
                        if s != 0.0 {
                            if k == m {
                                if l != m {
                                    a[k][k - 1] = -a[k][k - 1];
                                }
                            } else {
                                a[k][k - 1] = -s * x;
                            }
                            p += s;
                            x = p / s;
                            y = q / s;
                            z = r / s;
                            q /= p;
                            r /= p;
                            for j in k..=n {
                                p = a[k][j] + q * a[k + 1][j];
                                if k != n - 1 {
                                    p += r * a[k + 2][j];
                                    a[k + 2][j] -= p * z;
                                }
                                a[k + 1][j] -= p * y;
                                a[k][j] -= p * x;
                            }
                            let mmin = if n < k + 3 { n } else { k + 3 };
                            for i in l..=mmin {
                                p = x * a[i][k] + y * a[i][k + 1];
                                if k != n - 1 {
                                    p += z * a[i][k + 2];
                                    a[i][k + 2] -= p * r;
                                }
                                a[i][k + 1] -= p * q;
                                a[i][k] -= p;
                            }
                        }
                        k += 1;
                    }
                }
            }
            if nn < 0 || (l as isize) >= nn - 1 {
                break;
            }
        }
    }
    let mut out = [(0.0, 0.0); N];
    for (o, (&re, &im)) in out.iter_mut().zip(wr.iter().zip(&wi)) {
        if !re.is_finite() || !im.is_finite() {
            return None;
        }
        *o = (re, im);
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn companion(coeffs_desc: &[f64]) -> [[f64; 4]; 4] {
        // Monic z^4 + c3 z^3 + … + c0, coefficients given as [c3, c2, c1, c0].
        let mut m = [[0.0; 4]; 4];
        for j in 0..4 {
            m[0][j] = -coeffs_desc[j];
        }
        for i in 1..4 {
            m[i][i - 1] = 1.0;
        }
        m
    }

    #[test]
    fn eigenvalues_recover_known_real_and_complex_roots() {
        // (z − 2)(z + 0.5)(z² − 2·0.6 z + 0.6² + 0.8²) = roots 2, −0.5, 0.6 ± 0.8i.
        // Expanded: z^4 − 2.7 z^3 + 2.6 z^2 − 0.5 z... computed by convolution below.
        let p1 = [1.0, -1.5, -1.0]; // (z−2)(z+0.5) = z² − 1.5 z − 1
        let p2 = [1.0, -1.2, 1.0];
        let mut c = [0.0; 5];
        for (i, a) in p1.iter().enumerate() {
            for (j, b) in p2.iter().enumerate() {
                c[i + j] += a * b;
            }
        }
        let mut m = companion(&c[1..]);
        let mut roots = eigenvalues(&mut m).unwrap().to_vec();
        roots.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let want = [(-0.5, 0.0), (0.6, -0.8), (0.6, 0.8), (2.0, 0.0)];
        for (g, w) in roots.iter().zip(&want) {
            assert!(
                (g.0 - w.0).abs() < 1e-9 && (g.1 - w.1).abs() < 1e-9,
                "{roots:?}"
            );
        }
    }

    #[test]
    fn eigenvalues_of_an_eleventh_order_polynomial_match_its_roots() {
        // Roots at radius 0.9 and angles k·0.5 rad (k = 1..5) in conjugate pairs, plus z = 0.3.
        let mut poly = vec![1.0, -0.3];
        for k in 1..=5 {
            let (re, rr) = (0.9 * (0.5 * k as f64).cos(), 0.81);
            let q = [1.0, -2.0 * re, rr];
            let mut next = vec![0.0; poly.len() + 2];
            for (i, a) in poly.iter().enumerate() {
                for (j, b) in q.iter().enumerate() {
                    next[i + j] += a * b;
                }
            }
            poly = next;
        }
        let mut m = [[0.0; 11]; 11];
        for j in 0..11 {
            m[0][j] = -poly[j + 1];
        }
        for i in 1..11 {
            m[i][i - 1] = 1.0;
        }
        let roots = eigenvalues(&mut m).unwrap();
        let mut angles: Vec<f64> = roots
            .iter()
            .filter(|r| r.1 > 1e-6)
            .map(|r| r.1.atan2(r.0))
            .collect();
        angles.sort_by(f64::total_cmp);
        for (k, a) in angles.iter().enumerate() {
            assert!((a - 0.5 * (k + 1) as f64).abs() < 1e-7, "{angles:?}");
        }
        assert!(roots.iter().any(|r| (r.0 - 0.3).abs() < 1e-9 && r.1 == 0.0));
    }

    #[test]
    fn lpc_of_an_all_pole_impulse_response_recovers_its_coefficients() {
        // The autocorrelation of y[n] = 1.3 y[n−1] − 0.8 y[n−2] + δ[n] obeys the Yule–Walker
        // equations exactly, so order-11 LPC finds a1 = −1.3, a2 = 0.8 and zeros above.
        let mut y = vec![0.0f64; 2000];
        y[0] = 1.0;
        y[1] = 1.3;
        for n in 2..y.len() {
            y[n] = 1.3 * y[n - 1] - 0.8 * y[n - 2];
        }
        let a = lpc(&y);
        assert!(
            (a[1] + 1.3).abs() < 1e-9 && (a[2] - 0.8).abs() < 1e-9,
            "{a:?}"
        );
        assert!(a[3..].iter().all(|v| v.abs() < 1e-9), "{a:?}");
    }

    #[test]
    fn silent_frame_has_no_formants() {
        let fa = FormantAnalyzer::new();
        let mut s = fa.scratch();
        let spec = vec![Complex::new(0.0, 0.0); NFFT20 / 2 + 1];
        assert_eq!(fa.frame(&spec, &mut s), Formants::default());
    }
}

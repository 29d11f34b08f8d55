//! Method `exact`: a fast analytic approximation of `exact-mc`, the probability
//! that the noisy squared height `h^2 = D(p1,p2,p3,pu) / D(p1,p2,p3)` is
//! non-negative, from its first three cumulants.

use nalgebra::Vector3;

use super::gauss::norm_cdf;
use super::noise::{TriadUncertainty, finish};
use crate::Result;
use crate::cayley_menger::det4_times_4;

/// Below this skewness the distribution is taken as Gaussian.
const GAUSSIAN_SKEW: f64 = 1e-4;

/// Approximates [`super::solvability_exact_mc`] (the real condition
/// `D(p~1,p~2,p~3,p_u) >= 0`) analytically.
///
/// How: trilateration sees six lengths, `y = (d12, d13, d23, l1, l2, l3)`.
/// The ranges are exactly Gaussian; the noisy sides are taken as Gaussian with
/// their first-order covariance and second-order mean shift (see
/// [`TriadUncertainty`]). The squared height above the noisy base,
/// `f(y) = h^2 = D(p1,p2,p3,pu) / D(p1,p2,p3)` (Eq. 3.8: `k3^2 D(p1,p2,p3)`),
/// is expanded to second order around the true lengths with analytic
/// derivatives of the Cayley-Menger determinants (App. A). In whitened
/// coordinates `f ~ c + b^T w + w^T M w / 2`, whose cumulants are
/// `k1 = c + tr M / 2`, `k2 = |b|^2 + tr M^2 / 2`, `k3 = 3 b^T M b + tr M^3`.
/// `P(f >= 0)` is then that of a shifted gamma with the same three cumulants
/// (Pearson type III), its CDF by the Wilson-Hilferty cube root; a Gaussian
/// when the skewness vanishes. `h^2` rather than `D` is expanded because the
/// random base area `D(p1,p2,p3)` only rescales `D` and adds curvature.
///
/// Accuracy against `exact-mc` with 100,000 samples, 3 m equilateral triad,
/// sigma_p = sigma_l = 0.1 m, 1 m grid over [-8, 8]^2 at z = 0.5 and 1.25 m:
/// at most 0.009, 0.0016 on average (test
/// `solvability_exact::exact_agrees_with_exact_mc_on_the_acceptance_grid`).
/// A Gaussian with the same two cumulants (a naive second-order delta method)
/// is off by up to 0.03 there when expanding `D`, 0.04 when expanding `h^2`.
/// The error grows with the noise: at most 0.021 with sigma_p = 0.3 m and
/// sigma_pz = 0.05 m, 0.011 with sigma_l = 0.3 m.
///
/// Those bounds hold on that integer grid only, whose nearest point to a
/// station, (0, 2), is 0.27 m from station 3 horizontally and 0.5 m above it. The second-order expansion needs the ranges and sides
/// large against their sigmas and the noise small against the base; near a
/// station or at large noise it is worse (exact vs exact-mc with 400,000
/// samples, seed 5, same triad, sigma_pz = 0; scratch runs, not tests):
/// - 0.1 m above station 1, sigma_p = sigma_l = 0.1 m: 0.289 vs 0.203;
/// - on station 1 at z = 0: 0.158 vs 0.060 (0.1 / 0.1 m), 0.373 vs 0.131
///   (sigma_p = 0, sigma_l = 0.1 m);
/// - sigma_p = 0.1 m, sigma_l = 0.01 m, 0.05 m above station 1: exactly 0 vs
///   0.056, because the fitted shifted gamma's support ends above 0 (the
///   `g_threshold <= 0` branch of `prob_nonnegative`) while the real
///   distribution has a tail there;
/// - sigma_p = sigma_l = 1 m at the centre, z = 1.25 m: 0.376 vs 0.240;
/// - errors up to 0.087 with sigma_p = sigma_l = 0.3 m.
///
/// Use `exact-mc` within a few sigmas of a station and when the sigmas are
/// not small against the sides.
pub fn solvability_exact(triad: &TriadUncertainty, receiver: &Vector3<f64>) -> Result<f64> {
    let l = triad.ranges(receiver)?;
    let [k1, k2, k3] = height_cumulants(triad, &l);
    // A mean h^2 within rounding below zero is zero (a receiver in the base
    // plane), as in `trilaterate`; `TriadUncertainty::height_slack`.
    // (Computed only for a negative mean: the slack costs about a tenth of the call.)
    let k1 = if k1 < 0.0 && k1 >= -triad.height_slack(receiver, &l) {
        0.0
    } else {
        k1
    };
    finish(prob_nonnegative(k1, k2, k3))
}

/// First three cumulants of the second-order expansion of the noisy `h^2`.
///
/// With `f` the function of the squared lengths `S = (s12, s13, s23, r1, r2, r3)`,
/// its gradient `g` and Hessian `H` over `S`, the lengths `y` (`S = y^2`) and
/// the whitening `y = y0 + W w`, `W = blockdiag(L_s, sigma_l I)`:
/// `b = V^T g` and `M = V^T H V + 2 W^T diag(g) W` with `V = 2 diag(y) W`.
pub(crate) fn height_cumulants(t: &TriadUncertainty, l: &[f64; 3]) -> [f64; 3] {
    // Squared lengths in the order [s12, s13, s23, r1, r2, r3]; det4 names
    // them c, b, a (sides opposite p3, p2, p1) and p, q, r.
    let [c, b, a] = t.side_sq;
    let [p, q, r] = [l[0] * l[0], l[1] * l[1], l[2] * l[2]];

    // E = 4 D(p1,p2,p3,pu) (crate::cayley_menger::det4), its gradient and Hessian.
    let e = det4_times_4(c, b, a, p, q, r);
    let ea = p * (b + c + q + r - 2.0 * a - p) + b * q + c * r - b * c - q * r;
    let eb = q * (a + c + p + r - 2.0 * b - q) + a * p + c * r - a * c - p * r;
    let ec = r * (a + b + p + q - 2.0 * c - r) + a * p + b * q - a * b - p * q;
    let ep = a * (b + c + q + r - a - 2.0 * p) + b * q + c * r - b * r - c * q;
    let eq = b * (a + c + p + r - b - 2.0 * q) + a * p + c * r - a * r - c * p;
    let er = c * (a + b + p + q - c - 2.0 * r) + a * p + b * q - a * q - b * p;
    let h4 = [
        [
            -2.0 * r,
            r + q - a,
            r + p - b,
            r + a - q,
            r + b - p,
            a + b + p + q - 2.0 * c - 2.0 * r,
        ],
        [
            r + q - a,
            -2.0 * q,
            p + q - c,
            q + a - r,
            a + c + p + r - 2.0 * b - 2.0 * q,
            q + c - p,
        ],
        [
            r + p - b,
            p + q - c,
            -2.0 * p,
            b + c + q + r - 2.0 * a - 2.0 * p,
            p + b - r,
            p + c - q,
        ],
        [
            r + a - q,
            q + a - r,
            b + c + q + r - 2.0 * a - 2.0 * p,
            -2.0 * a,
            a + b - c,
            a + c - b,
        ],
        [
            r + b - p,
            a + c + p + r - 2.0 * b - 2.0 * q,
            p + b - r,
            a + b - c,
            -2.0 * b,
            b + c - a,
        ],
        [
            a + b + p + q - 2.0 * c - 2.0 * r,
            q + c - p,
            p + c - q,
            a + c - b,
            b + c - a,
            -2.0 * c,
        ],
    ];

    // f = D4 / D3, with D3 = D(p1,p2,p3) of the base (gradient g3 over the
    // sides, Hessian -1/2 on the diagonal and +1/2 off it):
    // g = (g4 - f g3) / D3 and H = (H4 - g g3^T - g3 g^T - f H3) / D3.
    let i3 = 1.0 / t.d3;
    let f0 = 0.25 * e * i3;
    let g3 = [0.5 * (a + b - c), 0.5 * (a + c - b), 0.5 * (b + c - a)];
    let g4 = [ec, eb, ea, ep, eq, er].map(|v| 0.25 * v);
    let mut g = [0.0; 6];
    for k in 0..6 {
        let side = if k < 3 { f0 * g3[k] } else { 0.0 };
        g[k] = (g4[k] - side) * i3;
    }
    let mut h = [[0.0; 6]; 6];
    for j in 0..6 {
        for k in j..6 {
            let mut v = 0.25 * h4[j][k];
            if j < 3 {
                v -= g3[j] * g[k];
                if k < 3 {
                    v -= g[j] * g3[k] + f0 * if j == k { -0.5 } else { 0.5 };
                }
            }
            h[j][k] = v * i3;
            h[k][j] = v * i3;
        }
    }

    // V = 2 diag(y) W: the side block is precomputed, the range block is
    // diagonal, 2 sigma_l l_k.
    let vs = &t.side_v;
    let ls = &t.side_w;
    let vr = [
        2.0 * t.sigma_l * l[0],
        2.0 * t.sigma_l * l[1],
        2.0 * t.sigma_l * l[2],
    ];
    let mut bw = [0.0; 6];
    let mut m = [[0.0; 6]; 6];
    for n in 0..3 {
        bw[n] = (0..3).map(|i| vs[i][n] * g[i]).sum();
        bw[3 + n] = vr[n] * g[3 + n];
    }
    // Side-side: V_s^T H_ss V_s + 2 L_s^T diag(g_s) L_s.
    let mut hv = [[0.0; 3]; 3];
    for i in 0..3 {
        for n in 0..3 {
            hv[i][n] = (0..3).map(|k| h[i][k] * vs[k][n]).sum();
        }
    }
    for n in 0..3 {
        for o in n..3 {
            let v: f64 = (0..3)
                .map(|i| vs[i][n] * hv[i][o] + 2.0 * ls[i][n] * g[i] * ls[i][o])
                .sum();
            m[n][o] = v;
            m[o][n] = v;
        }
        // Side-range: V_s^T H_sr diag(v_r).
        for k in 0..3 {
            let v: f64 = (0..3).map(|i| vs[i][n] * h[i][3 + k]).sum::<f64>() * vr[k];
            m[n][3 + k] = v;
            m[3 + k][n] = v;
        }
    }
    // Range-range: diag(v_r) H_rr diag(v_r) + 2 sigma_l^2 diag(g_r).
    for j in 0..3 {
        for k in j..3 {
            let v = vr[j] * h[3 + j][3 + k] * vr[k];
            m[3 + j][3 + k] = v;
            m[3 + k][3 + j] = v;
        }
        m[3 + j][3 + j] += 2.0 * t.sigma_l * t.sigma_l * g[3 + j];
    }

    // tr M, tr M^2 = |M|_F^2, b^T M b, and tr M^3 = sum_ij (M^2)_ij M_ij.
    // |tr M^3| <= (tr M^2)^(3/2), so when the quadratic part carries under 1 %
    // of the variance its share of the skewness is below 1e-3 (a probability
    // change below 1e-4) and the 6x6 product is skipped.
    let (mut tr, mut tr2, mut bb) = (0.0, 0.0, 0.0);
    let mut mb = [0.0; 6];
    for i in 0..6 {
        tr += m[i][i];
        bb += bw[i] * bw[i];
        for k in 0..6 {
            tr2 += m[i][k] * m[i][k];
            mb[k] += m[k][i] * bw[i];
        }
    }
    let mut tr3 = 0.0;
    if tr2 > 0.01 * (bb + 0.5 * tr2) {
        // tr M^3 = sum_ij (M^2)_ij M_ij with rows of M^2 built two columns
        // at a time (independent sums that the compiler packs in pairs).
        for i in 0..6 {
            let mut r01 = [0.0; 2];
            let mut r23 = [0.0; 2];
            let mut r45 = [0.0; 2];
            for (&mik, mk) in m[i].iter().zip(&m) {
                r01[0] += mik * mk[0];
                r01[1] += mik * mk[1];
                r23[0] += mik * mk[2];
                r23[1] += mik * mk[3];
                r45[0] += mik * mk[4];
                r45[1] += mik * mk[5];
            }
            let mi = &m[i];
            tr3 += (r01[0] * mi[0] + r01[1] * mi[1])
                + (r23[0] * mi[2] + r23[1] * mi[3])
                + (r45[0] * mi[4] + r45[1] * mi[5]);
        }
    }
    let bmb: f64 = (0..6).map(|k| bw[k] * mb[k]).sum();
    let shift: f64 = (0..3).map(|k| g[k] * t.side_shift_sq[k]).sum();
    [f0 + shift + 0.5 * tr, bb + 0.5 * tr2, 3.0 * bmb + tr3]
}

/// `P(Q >= 0)` for `Q` with cumulants `k1, k2, k3`, by the shifted gamma of the
/// same skewness (Pearson III) and the Wilson-Hilferty approximation of its
/// CDF. Zero variance gives the deterministic answer `Q = k1 >= 0`.
pub(crate) fn prob_nonnegative(k1: f64, k2: f64, k3: f64) -> f64 {
    if k2.is_nan() || k1.is_nan() {
        return f64::NAN;
    }
    if k2 <= 0.0 {
        return if k1 >= 0.0 { 1.0 } else { 0.0 };
    }
    let sd = k2.sqrt();
    let skew = k3 / (k2 * sd);
    // NaN skew (k3 non-finite) falls back to the Gaussian too.
    if skew.abs() < GAUSSIAN_SKEW || skew.is_nan() {
        return norm_cdf(k1 / sd);
    }
    // Q = k1 + sd * s (G - k) / sqrt(k), G ~ Gamma(k, 1), k = 4 / skew^2.
    let shape = 4.0 / (skew * skew);
    let root = shape.sqrt();
    let s = skew.signum();
    // Q >= 0  <=>  s (G - k) >= -k1/sd * sqrt(k).
    let g_threshold = shape - s * (k1 / sd) * root;
    let gamma_cdf = if g_threshold <= 0.0 {
        0.0
    } else {
        // Wilson-Hilferty: P(G <= x) = Phi((cbrt(x/k) - 1 + 1/(9k)) 3 sqrt(k)),
        // with cbrt(x/k) - 1 = (x/k - 1) / (a^2 + a + 1), a = cbrt(x/k), free of
        // the cancellation that large shapes would otherwise amplify.
        let ratio = g_threshold / shape;
        let cube = cbrt_positive(ratio);
        let minus_one = (-s * (k1 / sd) / root) / (cube * cube + cube + 1.0);
        norm_cdf((minus_one + 1.0 / (9.0 * shape)) * 3.0 * root)
    };
    if s > 0.0 { 1.0 - gamma_cdf } else { gamma_cdf }
}

/// Cube root of a positive finite `x` to 1e-13 relative: exponent-splitting
/// first guess (within 6 %), then two Halley steps `y <- y (y^3 + 2x) / (2y^3 + x)`
/// (cubic convergence: 5e-5, then 3e-14). Enough where it is used, since
/// `cbrt(x) - 1` is formed without cancellation; twice as fast as `f64::cbrt`.
#[inline]
fn cbrt_positive(x: f64) -> f64 {
    if !(x > 0.0 && x.is_finite()) {
        return x.cbrt();
    }
    // Exponent / 3 on the raw bits (Kahan's trick) for the first guess.
    let bits = x.to_bits();
    let mut y = f64::from_bits(bits / 3 + 0x2a9f_7893_782d_a1ce);
    for _ in 0..2 {
        let y3 = y * y * y;
        y *= (y3 + 2.0 * x) / (2.0 * y3 + x);
    }
    y
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    #[test]
    fn cbrt_positive_is_accurate_over_many_decades() {
        let mut x = 1e-300;
        while x < 1e300 {
            let (got, want) = (super::cbrt_positive(x), x.cbrt());
            assert!(
                (got - want).abs() <= 1e-13 * want,
                "cbrt({x:e}) = {got:e}, want {want:e}"
            );
            x *= 1.37;
        }
    }

    use super::*;
    use crate::cayley_menger::{det3, det4};
    use nalgebra::{SMatrix, SVector};

    #[test]
    fn prob_nonnegative_matches_gamma_and_gaussian_limits() {
        // Vanishing skewness: the Gaussian.
        let p = prob_nonnegative(1.0, 4.0, 0.0);
        assert!((p - norm_cdf(0.5)).abs() < 1e-12, "{p}");
        // Q = 2 G - 8 with G ~ Gamma(4, 1): cumulants 0, 16, 64, and
        // P(G >= 4) = e^-4 (1 + 4 + 8 + 32/3) = 0.433470. Wilson-Hilferty is
        // good to ~1e-3 at shape 4 (and ~6e-3 at shape 1, the exponential).
        let want = (-4f64).exp() * (1.0 + 4.0 + 8.0 + 32.0 / 3.0);
        let p = prob_nonnegative(0.0, 16.0, 64.0);
        assert!((p - want).abs() < 1.5e-3, "{p} vs {want}");
        // Mirror: -(2 G - 8) >= 0 <=> G <= 4.
        let p = prob_nonnegative(0.0, 16.0, -64.0);
        assert!((p - (1.0 - want)).abs() < 1.5e-3, "{p} vs {}", 1.0 - want);
        // Exponential: Q = X - 1, X ~ Exp(mean 2), P = exp(-1/2).
        let p = prob_nonnegative(1.0, 4.0, 16.0);
        assert!((p - (-0.5f64).exp()).abs() < 8e-3, "{p} vs {}", (-0.5f64).exp());
        assert_eq!(prob_nonnegative(-1.0, 0.0, 0.0), 0.0);
        assert_eq!(prob_nonnegative(0.0, 0.0, 0.0), 1.0);
    }

    #[test]
    fn height_cumulants_without_noise_are_the_squared_height() {
        let stations = [
            Vector3::new(-1.4982, -0.8650, 0.0),
            Vector3::new(1.4982, -0.8650, 0.0),
            Vector3::new(0.0, 1.7300, 0.0),
        ];
        let zero = nalgebra::Matrix3::zeros();
        let t = TriadUncertainty::new(stations, [zero; 3], 0.0).unwrap();
        let u = Vector3::new(0.7, -2.0, 1.3);
        let l = t.ranges(&u).unwrap();
        let [k1, k2, k3] = height_cumulants(&t, &l);
        assert!((k1 - 1.69).abs() < 1e-9, "h^2 {k1}");
        assert_eq!((k2, k3), (0.0, 0.0));
    }

    /// The analytic cumulants against the same expansion built from finite
    /// differences of `f(y) = D4/D3` over the six lengths, with full 3D
    /// station covariances (so every block of the Hessian counts).
    #[test]
    fn analytic_cumulants_match_finite_difference_expansion() {
        let stations = [
            Vector3::new(0.1, -0.2, 0.0),
            Vector3::new(2.5, 0.3, 0.1),
            Vector3::new(0.4, 1.9, -0.2),
        ];
        let cov = [
            nalgebra::Matrix3::new(0.02, 0.004, 0.001, 0.004, 0.01, 0.0, 0.001, 0.0, 0.005),
            nalgebra::Matrix3::from_diagonal(&Vector3::new(0.01, 0.03, 0.0)),
            nalgebra::Matrix3::from_diagonal(&Vector3::new(0.015, 0.015, 0.002)),
        ];
        let t = TriadUncertainty::new(stations, cov, 0.12).unwrap();
        let u = Vector3::new(1.1, 0.6, 0.9);
        let l = t.ranges(&u).unwrap();
        let f = |y: &[f64; 6]| {
            let s = y.map(|v| v * v);
            det4(s[0], s[1], s[2], s[3], s[4], s[5]) / det3(s[0], s[1], s[2])
        };
        let y0 = [t.side[0], t.side[1], t.side[2], l[0], l[1], l[2]];
        let mut w = SMatrix::<f64, 6, 6>::zeros();
        w.fixed_view_mut::<3, 3>(0, 0).copy_from(&t.side_l);
        for k in 3..6 {
            w[(k, k)] = t.sigma_l;
        }
        // f along whitened directions: fw(x) = f(y0 + W x).
        let fw = |x: &SVector<f64, 6>| {
            let dy = w * x;
            f(&std::array::from_fn(|k| y0[k] + dy[k]))
        };
        let h = 1e-2;
        let e = |i: usize| SVector::<f64, 6>::from_fn(|r, _| if r == i { h } else { 0.0 });
        let mut b = SVector::<f64, 6>::zeros();
        let mut m = SMatrix::<f64, 6, 6>::zeros();
        for i in 0..6 {
            b[i] = (fw(&e(i)) - fw(&-e(i))) / (2.0 * h);
            for j in 0..6 {
                m[(i, j)] = (fw(&(e(i) + e(j))) - fw(&(e(i) - e(j))) - fw(&(e(j) - e(i)))
                    + fw(&(-e(i) - e(j))))
                    / (4.0 * h * h);
            }
        }
        let gy = w.transpose().pseudo_inverse(1e-12).unwrap() * b;
        let shift: f64 = (0..3).map(|k| gy[k] * t.side_shift[k]).sum();
        let m2 = m * m;
        let want = [
            f(&y0) + shift + 0.5 * m.trace(),
            b.dot(&b) + 0.5 * m2.trace(),
            3.0 * (b.transpose() * m * b)[0] + (m2 * m).trace(),
        ];
        let got = height_cumulants(&t, &l);
        for k in 0..3 {
            assert!(
                (got[k] - want[k]).abs() < 1e-5 * want[k].abs().max(1e-3),
                "cumulant {}: analytic {} finite differences {}",
                k + 1,
                got[k],
                want[k]
            );
        }
    }
}

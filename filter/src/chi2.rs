//! Quantiles of the chi-squared distribution, for the gate of each feature update.
//!
//! `P(k/2, x/2) = p` is solved for `x`, with `P` the regularized lower incomplete gamma function:
//! a Wilson-Hilferty start `x0 = k (1 - 2/(9k) + z sqrt(2/(9k)))^3` (`z` the normal quantile), then
//! Newton steps `x -= (P(k/2, x/2) - p) / f(x)` with the density `f(x) = x^(k/2-1) e^(-x/2) /
//! (2^(k/2) Gamma(k/2))`, safeguarded by bisection.

/// The `p`-quantile of the chi-squared distribution with `dof >= 1` degrees of freedom, `0 < p < 1`.
pub fn chi2_quantile(p: f64, dof: usize) -> f64 {
    assert!(dof >= 1 && p > 0.0 && p < 1.0, "chi2_quantile({p}, {dof})");
    let k = dof as f64;
    let a = 0.5 * k;
    let c = 2.0 / (9.0 * k);
    let start = k * (1.0 - c + normal_quantile(p) * c.sqrt()).powi(3);
    let (mut lo, mut hi) = (0.0, f64::INFINITY);
    let mut x = if start > 0.0 { start } else { 0.5 * k };
    let log_norm = a * std::f64::consts::LN_2 + ln_gamma(a);
    for _ in 0..100 {
        let f = regularized_lower_gamma(a, 0.5 * x) - p;
        if f > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        let density = ((a - 1.0) * x.ln() - 0.5 * x - log_norm).exp();
        let mut next = x - f / density;
        if !(next > lo && next < hi && next.is_finite()) {
            next = if hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                2.0 * x
            };
        }
        if (next - x).abs() <= 1e-14 * x {
            return next;
        }
        x = next;
    }
    x
}

/// The standard normal quantile, Acklam's rational approximation (relative error below 1.2e-9;
/// only a starting point here).
fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383_577_518_672_69e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// `ln Gamma(x)` for `x > 0` (Lanczos, g = 7, 9 terms; relative error ~1e-15).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let sum = G[1..]
        .iter()
        .enumerate()
        .fold(G[0], |s, (i, g)| s + g / (x + 1.0 + i as f64));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// `P(a, x)`: by its series for `x < a + 1`, else `1 - Q(a, x)` by Lentz's continued fraction.
fn regularized_lower_gamma(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let log_prefactor = a * x.ln() - x - ln_gamma(a);
    if x < a + 1.0 {
        let (mut term, mut sum, mut n) = (1.0 / a, 1.0 / a, a);
        while term.abs() > sum.abs() * 1e-16 {
            n += 1.0;
            term *= x / n;
            sum += term;
        }
        (sum.ln() + log_prefactor).exp()
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..1000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            d = if d.abs() < tiny { tiny } else { d };
            c = b + an / c;
            c = if c.abs() < tiny { tiny } else { c };
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        1.0 - (h.ln() + log_prefactor).exp()
    }
}

/// The quantiles of one confidence for 1, 2, ... degrees of freedom, computed once.
#[derive(Clone, Debug)]
pub struct Chi2Table {
    confidence: f64,
    quantiles: Vec<f64>,
}

impl Chi2Table {
    /// Quantiles of `confidence` up to `max_dof` degrees of freedom (more are computed on demand).
    pub fn new(confidence: f64, max_dof: usize) -> Self {
        Self {
            confidence,
            quantiles: (1..=max_dof)
                .map(|k| chi2_quantile(confidence, k))
                .collect(),
        }
    }

    /// The quantile for `dof >= 1` degrees of freedom.
    pub fn get(&self, dof: usize) -> f64 {
        match self.quantiles.get(dof.wrapping_sub(1)) {
            Some(&q) => q,
            None => chi2_quantile(self.confidence, dof),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_tables() {
        // Reference values to the printed digits (e.g. NIST/SEMATECH tables, R's qchisq).
        let cases = [
            (0.95, 1, 3.841459),
            (0.95, 2, 5.991465),
            (0.95, 10, 18.307038),
            (0.95, 100, 124.342113),
            (0.99, 3, 11.344867),
            (0.05, 1, 0.003932),
            (0.5, 1, 0.454936),
            (0.999, 30, 59.702680),
            (0.025, 3, 0.215795),
        ];
        for (p, k, expected) in cases {
            let q = chi2_quantile(p, k);
            assert!(
                (q - expected).abs() < 1e-5 * expected.max(1.0),
                "chi2({p}, {k}) = {q}, expected {expected}"
            );
        }
    }

    #[test]
    fn quantile_inverts_the_distribution_function() {
        for k in [1, 2, 5, 17, 60, 250] {
            for p in [0.001, 0.1, 0.5, 0.9, 0.999] {
                let x = chi2_quantile(p, k);
                let back = regularized_lower_gamma(0.5 * k as f64, 0.5 * x);
                assert!((back - p).abs() < 1e-12, "k {k} p {p}: P(x) = {back}");
            }
        }
    }

    #[test]
    fn table_agrees_with_direct_evaluation_beyond_its_range() {
        // Equal up to rounding: the optimizer may evaluate one side at compile time.
        let t = Chi2Table::new(0.95, 4);
        for k in [3, 10] {
            let (a, b) = (t.get(k), chi2_quantile(0.95, k));
            assert!((a - b).abs() < 1e-12 * b, "k {k}: {a} vs {b}");
        }
    }
}

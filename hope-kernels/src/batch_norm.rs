//! BatchNorm in training mode as two passes forward (statistics, then normalise, with the
//! residual network's `relu(bn(x) + residual)` fused in) and two backward.
//!
//! flex (Burn 0.22) runs `batch_norm_train` and its backward as Burn's composed defaults
//! (swap-dims copies, reductions, broadcasts: about nine passes forward and twelve backward), and
//! the sum and ReLU after it as two more passes forward and about three backward. These compute
//! the same: the batch mean and biased variance per channel, `γ·(x − μ)/√(σ² + ε) + β`, and the
//! exact gradients with respect to `x`, `γ` and `β`.

use rayon::prelude::*;

use crate::parallel::par_chunks_from;

/// What the forward keeps for the backward pass, per channel.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchStats {
    /// The batch mean over `N, H, W`.
    pub mean: Vec<f32>,
    /// The biased batch variance (what the running statistics are updated with, as Burn does).
    pub variance: Vec<f32>,
    /// `1/√(σ² + ε)`.
    pub inv_std: Vec<f32>,
}

/// What follows the norm: a residual to add, a ReLU.
#[derive(Debug, Clone, Copy, Default)]
pub struct Epilogue<'a> {
    /// Added after normalising, the output's shape.
    pub residual: Option<&'a [f32]>,
    /// `max(0, ·)` last; a NaN stays NaN, as Burn's ReLU (a diverged batch must show).
    pub relu: bool,
}

/// `epilogue(γ·(x − μ)/√(σ² + ε) + β)` with the batch statistics: per channel the mean, then
/// the mean squared deviation from it, accumulated in f64 per image row.
///
/// # Shapes
/// - `x`: `[n, c, h, w]`, `gamma`, `beta`: `[c]`, `epilogue.residual`: `[n, c, h, w]` →
///   (`[n, c, h, w]`, [`BatchStats`] of `[c]`)
pub fn batch_norm_forward(
    x: &[f32],
    [n, c, h, w]: [usize; 4],
    gamma: &[f32],
    beta: &[f32],
    epsilon: f64,
    epilogue: Epilogue,
) -> (Vec<f32>, BatchStats) {
    assert_eq!(x.len(), n * c * h * w, "a [{n}, {c}, {h}, {w}] input");
    assert_eq!((gamma.len(), beta.len()), (c, c), "γ and β per channel");
    if let Some(r) = epilogue.residual {
        assert_eq!(r.len(), x.len(), "a residual of the input's shape");
    }
    let hw = h * w;
    let count = (n * hw) as f64;
    let stats: Vec<(f32, f32)> = (0..c)
        .into_par_iter()
        .map(|ch| {
            let rows = || (0..n).map(|img| &x[(img * c + ch) * hw..][..hw]);
            let sum: f64 = rows().map(|r| r.iter().sum::<f32>() as f64).sum();
            let mean = (sum / count) as f32;
            let sq: f64 = rows()
                .map(|r| r.iter().map(|&v| (v - mean) * (v - mean)).sum::<f32>() as f64)
                .sum();
            (mean, (sq / count) as f32)
        })
        .collect();
    let mean: Vec<f32> = stats.iter().map(|s| s.0).collect();
    let variance: Vec<f32> = stats.iter().map(|s| s.1).collect();
    let inv_std: Vec<f32> = variance
        .iter()
        .map(|&v| 1.0 / (v + epsilon as f32).sqrt())
        .collect();
    let relu = epilogue.relu;
    let act = move |z: f32| if relu && z <= 0.0 { 0.0 } else { z };
    // Scale and shift of plane `i` (image · c + channel).
    let coefficients = |i: usize| {
        let ch = i % c;
        let scale = gamma[ch] * inv_std[ch];
        (scale, beta[ch] - mean[ch] * scale)
    };
    let out = match epilogue.residual {
        Some(rs) => par_chunks_from(n * c * hw, hw, |i| {
            let (scale, shift) = coefficients(i);
            let pairs = x[i * hw..(i + 1) * hw]
                .iter()
                .zip(&rs[i * hw..(i + 1) * hw]);
            pairs.map(move |(&v, &r)| act(v * scale + shift + r))
        }),
        None => par_chunks_from(n * c * hw, hw, |i| {
            let (scale, shift) = coefficients(i);
            x[i * hw..(i + 1) * hw]
                .iter()
                .map(move |&v| act(v * scale + shift))
        }),
    };
    let stats = BatchStats {
        mean,
        variance,
        inv_std,
    };
    (out, stats)
}

/// The gradient through a ReLU from its output `out`: `dy` where the output is positive (or
/// NaN, as Burn's `relu_backward` lets it through), else 0.
pub fn relu_backward(dy: &[f32], out: &[f32]) -> Vec<f32> {
    assert_eq!(dy.len(), out.len(), "a gradient per output");
    const PIECE: usize = 1 << 14;
    par_chunks_from(dy.len(), PIECE, |i| {
        let at = i * PIECE;
        let end = (at + PIECE).min(dy.len());
        let pairs = dy[at..end].iter().zip(&out[at..end]);
        pairs.map(|(&d, &o)| if o > 0.0 || o.is_nan() { d } else { 0.0 })
    })
}

/// The norm's gradients.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchNormGrads {
    /// `[n, c, h, w]`, when asked for.
    pub dx: Option<Vec<f32>>,
    /// `Σ dy·x̂` per channel.
    pub dgamma: Vec<f32>,
    /// `Σ dy` per channel.
    pub dbeta: Vec<f32>,
}

/// The gradients of `⟨γ·x̂ + β, dy⟩` (`x̂ = (x − μ)·inv_std`) with respect to `γ`, `β` and,
/// when `want_dx`, `x`: `dx = γ·inv_std·(dy − mean(dy) − x̂·mean(dy·x̂))`.
///
/// # Shapes
/// - `x`, `dy`: `[n, c, h, w]`, `gamma`: `[c]`; `stats` from [`batch_norm_forward`]
pub fn batch_norm_backward(
    x: &[f32],
    [n, c, h, w]: [usize; 4],
    gamma: &[f32],
    stats: (&[f32], &[f32]),
    dy: &[f32],
    want_dx: bool,
) -> BatchNormGrads {
    let (mean, inv_std) = stats;
    assert_eq!(
        (x.len(), dy.len()),
        (n * c * h * w, n * c * h * w),
        "[n, c, h, w]"
    );
    assert_eq!(
        (gamma.len(), mean.len(), inv_std.len()),
        (c, c, c),
        "per channel"
    );
    let hw = h * w;
    let sums: Vec<(f64, f64)> = (0..c)
        .into_par_iter()
        .map(|ch| {
            let (mut s, mut sx) = (0f64, 0f64);
            for img in 0..n {
                let at = (img * c + ch) * hw;
                let (xr, gr) = (&x[at..at + hw], &dy[at..at + hw]);
                let (mut a, mut b) = (0f32, 0f32);
                for (&xv, &g) in xr.iter().zip(gr) {
                    a += g;
                    b += g * (xv - mean[ch]);
                }
                s += a as f64;
                sx += b as f64 * inv_std[ch] as f64;
            }
            (s, sx)
        })
        .collect();
    let dx = want_dx.then(|| {
        let count = (n * hw) as f64;
        par_chunks_from(n * c * hw, hw, |i| {
            let ch = i % c;
            let (s, sx) = sums[ch];
            let k = gamma[ch] * inv_std[ch];
            let mean_dy = (s / count) as f32;
            let mean_dy_xhat = (sx / count) as f32;
            let at = i * hw;
            let pairs = x[at..at + hw].iter().zip(&dy[at..at + hw]);
            pairs.map(move |(&xv, &g)| {
                let xhat = (xv - mean[ch]) * inv_std[ch];
                k * (g - mean_dy - xhat * mean_dy_xhat)
            })
        })
    });
    BatchNormGrads {
        dx,
        dgamma: sums.iter().map(|s| s.1 as f32).collect(),
        dbeta: sums.iter().map(|s| s.0 as f32).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::values;

    /// The forward normalises each channel to mean β and standard deviation |γ| (before the
    /// epilogue); the gradients equal central differences of `⟨relu(bn(x) + r), dy⟩`.
    #[test]
    fn forward_and_gradients_match_their_definitions() {
        let dims = [3, 2, 4, 5];
        let len = 3 * 2 * 4 * 5;
        let x: Vec<f32> = values(len, 1).iter().map(|v| 2.0 * v + 0.5).collect();
        let (gamma, beta) = (vec![1.5, -0.5], vec![0.25, 1.0]);
        let (out, stats) = batch_norm_forward(&x, dims, &gamma, &beta, 1e-5, Epilogue::default());
        for ch in 0..2 {
            let vals: Vec<f64> = (0..3)
                .flat_map(|i| out[(i * 2 + ch) * 20..][..20].iter().map(|&v| v as f64))
                .collect();
            let m = vals.iter().sum::<f64>() / 60.0;
            let sd = (vals.iter().map(|v| (v - m).powi(2)).sum::<f64>() / 60.0).sqrt();
            assert!((m - beta[ch] as f64).abs() < 1e-5, "{m}");
            assert!((sd - (gamma[ch] as f64).abs()).abs() < 1e-3, "{sd}");
        }
        let r = values(len, 2);
        let dy = values(len, 3);
        let loss = |x: &[f32], gamma: &[f32], beta: &[f32]| -> f64 {
            let epilogue = Epilogue {
                residual: Some(&r),
                relu: true,
            };
            let (y, _) = batch_norm_forward(x, dims, gamma, beta, 1e-5, epilogue);
            y.iter().zip(&dy).map(|(&a, &b)| a as f64 * b as f64).sum()
        };
        let epilogue = Epilogue {
            residual: Some(&r),
            relu: true,
        };
        let (y, stats_r) = batch_norm_forward(&x, dims, &gamma, &beta, 1e-5, epilogue);
        assert_eq!(stats_r, stats);
        let masked = relu_backward(&dy, &y);
        let grads = batch_norm_backward(
            &x,
            dims,
            &gamma,
            (&stats.mean, &stats.inv_std),
            &masked,
            true,
        );
        let h = 1e-2f32;
        let numeric = |f: &dyn Fn(f32) -> f64| (f(h) - f(-h)) / (2.0 * h as f64);
        for ch in 0..2 {
            let dg = numeric(&|e| {
                let mut g = gamma.clone();
                g[ch] += e;
                loss(&x, &g, &beta)
            });
            let db = numeric(&|e| {
                let mut b = beta.clone();
                b[ch] += e;
                loss(&x, &gamma, &b)
            });
            assert!((dg - grads.dgamma[ch] as f64).abs() < 2e-2, "γ{ch}: {dg}");
            assert!((db - grads.dbeta[ch] as f64).abs() < 2e-2, "β{ch}: {db}");
        }
        let dx = grads.dx.unwrap();
        for i in [0, 7, 33, 59, 100, 119] {
            let d = numeric(&|e| {
                let mut xe = x.clone();
                xe[i] += e;
                loss(&xe, &gamma, &beta)
            });
            assert!((d - dx[i] as f64).abs() < 2e-2, "x{i}: {d} vs {}", dx[i]);
        }
    }
}

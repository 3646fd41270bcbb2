//! What the kernels' tests share: deterministic values, thread pools, the relative error, the
//! direct convolution in f64 (the reference every convolution path is checked against), and a
//! check of a kernel's three results on one thread and on two.

/// The direct convolution of `x` (`[n, c, h, w]`) with `weight` (`[co, c, k, k]`) at
/// `stride` and `pad`, and the gradients of `⟨y, dy⟩`: `[y, dx, dW]` in f64, the reference
/// of the kernels' own tests.
pub fn direct_conv(
    x: &[f32],
    weight: &[f32],
    dy: &[f32],
    [n, c, h, w]: [usize; 4],
    [co, k, stride, pad]: [usize; 4],
) -> [Vec<f64>; 3] {
    let (ho, wo) = (
        (h + 2 * pad - k) / stride + 1,
        (w + 2 * pad - k) / stride + 1,
    );
    let mut y = vec![0f64; n * co * ho * wo];
    let mut dx = vec![0f64; x.len()];
    let mut dw = vec![0f64; weight.len()];
    for b in 0..n {
        for o in 0..co {
            for (oy, ox) in (0..ho).flat_map(|oy| (0..wo).map(move |ox| (oy, ox))) {
                let yi = ((b * co + o) * ho + oy) * wo + ox;
                for i in 0..c {
                    for (ky, kx) in (0..k).flat_map(|ky| (0..k).map(move |kx| (ky, kx))) {
                        let iy = (oy * stride + ky).wrapping_sub(pad);
                        let ix = (ox * stride + kx).wrapping_sub(pad);
                        if iy < h && ix < w {
                            let xi = ((b * c + i) * h + iy) * w + ix;
                            let wi = ((o * c + i) * k + ky) * k + kx;
                            y[yi] += x[xi] as f64 * weight[wi] as f64;
                            dx[xi] += dy[yi] as f64 * weight[wi] as f64;
                            dw[wi] += dy[yi] as f64 * x[xi] as f64;
                        }
                    }
                }
            }
        }
    }
    [y, dx, dw]
}

/// Runs `kernels` (the forward, the input gradient and the weight gradient) on one thread
/// and on two, and checks each result against `reference` ([`direct_conv`]) to 1e-5
/// relative.
pub fn check_on_one_and_two_threads(
    case: &str,
    reference: &[Vec<f64>; 3],
    kernels: impl Fn() -> [Vec<f32>; 3] + Sync,
) {
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let got = pool.install(&kernels);
        for ((got, want), what) in
            got.iter()
                .zip(reference)
                .zip(["output", "input gradient", "weight gradient"])
        {
            assert!(
                max_rel(got, want) < 1e-5,
                "{case}, {threads} threads: {what}"
            );
        }
    }
}

pub fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

pub fn values(len: usize, seed: u32) -> Vec<f32> {
    let mut s = seed.wrapping_mul(2_654_435_761).max(1);
    (0..len)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            (s % 2001) as f32 / 1000.0 - 1.0
        })
        .collect()
}

pub fn max_rel(a: &[f32], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0f64, |m, v| m.max(v.abs())).max(1e-30);
    a.iter()
        .zip(b)
        .fold(0f64, |m, (&x, &y)| m.max((x as f64 - y).abs()))
        / scale
}

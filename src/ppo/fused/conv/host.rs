//! The convolutions on the host, channels last: im2col tiles and one GEMM per tile, tiles
//! sized by the problem (so any thread count gives the same bits), and their gradients.

use super::*;

/// Rows (output pixels) per tile of a forward pass.
pub(super) const ROWS: usize = 256;
/// Rows per tile of a weight gradient (one partial sum each).
pub(super) const GRAD_ROWS: usize = 1024;

/// NHWC dims.
#[derive(Clone, Copy, Debug)]
pub(super) struct Dims {
    pub(super) b: usize,
    pub(super) h: usize,
    pub(super) w: usize,
    pub(super) c: usize,
}

impl Dims {
    pub(super) fn of(shape: &[usize]) -> Self {
        assert_eq!(shape.len(), 4, "an NHWC tensor");
        Self {
            b: shape[0],
            h: shape[1],
            w: shape[2],
            c: shape[3],
        }
    }
    pub(super) fn pixels(&self) -> usize {
        self.b * self.h * self.w
    }
}

/// The 3×3 neighbourhoods (zero outside the map) of pixels `r0..r0 + rows` of `x` (flattened
/// over B, H, W) into `cols [rows × 9·C]`, tap `(ky, kx)` at columns `(ky·3 + kx)·C ..`.
#[inline(never)]
pub(super) fn im2col(x: &[f32], d: Dims, r0: usize, rows: usize, cols: &mut [f32]) {
    let c = d.c;
    for r in 0..rows {
        let p = r0 + r;
        let (bi, yx) = (p / (d.h * d.w), p % (d.h * d.w));
        let (y, xx) = (yx / d.w, yx % d.w);
        let row = &mut cols[r * 9 * c..(r + 1) * 9 * c];
        for ky in 0..3 {
            let iy = y as isize + ky as isize - 1;
            for kx in 0..3 {
                let ix = xx as isize + kx as isize - 1;
                let dst = &mut row[(ky * 3 + kx) * c..(ky * 3 + kx + 1) * c];
                if iy < 0 || iy >= d.h as isize || ix < 0 || ix >= d.w as isize {
                    dst.fill(0.0);
                } else {
                    let q = (bi * d.h + iy as usize) * d.w + ix as usize;
                    dst.copy_from_slice(&x[q * c..(q + 1) * c]);
                }
            }
        }
    }
}

/// `conv3×3(x) (+ bias)` with `w [9·Ci, co]`: `[B, H, W, co]`.
pub(super) fn conv3x3_host(
    x: &[f32],
    d: Dims,
    w: &[f32],
    bias: Option<&[f32]>,
    co: usize,
) -> Vec<f32> {
    let k = 9 * d.c;
    let mut out = vec![0f32; d.pixels() * co];
    out.par_chunks_mut(ROWS * co)
        .enumerate()
        .for_each_init(Vec::new, |cols, (t, o)| {
            let rows = o.len() / co;
            cols.resize(rows * k, 0.0);
            im2col(x, d, t * ROWS, rows, cols);
            gemm(o, rows, co, k, Mat::rows(cols, k), Mat::rows(w, co), false);
            if let Some(bias) = bias {
                for row in o.chunks_exact_mut(co) {
                    for (v, b) in row.iter_mut().zip(bias) {
                        *v += b;
                    }
                }
            }
        });
    out
}

/// The conv's weights for its input gradient: `wf[(ky·3 + kx)·Co + co, ci] = w[((2 − ky)·3 +
/// (2 − kx))·Ci + ci, co]` (the kernel flipped, in and out swapped), so that
/// `gx = conv3×3(gz)` with `wf`.
pub(super) fn flip_weights(w: &[f32], ci: usize, co: usize) -> Vec<f32> {
    let mut wf = vec![0f32; 9 * co * ci];
    for tap in 0..9 {
        let flipped = 8 - tap;
        for i in 0..ci {
            for o in 0..co {
                wf[(tap * co + o) * ci + i] = w[(flipped * ci + i) * co + o];
            }
        }
    }
    wf
}

/// `Σ_tiles cols(x)ᵀ · gz`: the conv's weight gradient `[9·Ci, Co]`, partial sums per tile of
/// [`GRAD_ROWS`] pixels added in tile order.
pub(super) fn conv3x3_weight_grad_host(x: &[f32], d: Dims, gz: &[f32], co: usize) -> Vec<f32> {
    let k = 9 * d.c;
    let partials: Vec<Vec<f32>> = gz
        .par_chunks(GRAD_ROWS * co)
        .enumerate()
        .map(|(t, g)| {
            let rows = g.len() / co;
            let mut cols = vec![0f32; rows * k];
            im2col(x, d, t * GRAD_ROWS, rows, &mut cols);
            let mut part = vec![0f32; k * co];
            gemm(
                &mut part,
                k,
                co,
                rows,
                Mat::t(&cols, k),
                Mat::rows(g, co),
                false,
            );
            part
        })
        .collect();
    sum_in_order(partials, k * co)
}

pub(super) fn sum_in_order(partials: Vec<Vec<f32>>, len: usize) -> Vec<f32> {
    let mut it = partials.into_iter();
    let mut sum = it.next().unwrap_or_else(|| vec![0f32; len]);
    for p in it {
        for (s, v) in sum.iter_mut().zip(&p) {
            *s += v;
        }
    }
    sum
}

/// Σ over rows of `g [rows × c]` by tiles in order.
pub(super) fn rows_sum_host(g: &[f32], c: usize) -> Vec<f32> {
    let partials: Vec<Vec<f32>> = g
        .par_chunks(GRAD_ROWS * c)
        .map(|t| {
            let mut s = vec![0f32; c];
            for row in t.chunks_exact(c) {
                for (a, v) in s.iter_mut().zip(row) {
                    *a += v;
                }
            }
            s
        })
        .collect();
    sum_in_order(partials, c)
}

/// Samples per tile for per-sample kernels (about [`ROWS`] pixels).
pub(super) fn samples_per_tile(pixels_per_sample: usize) -> usize {
    (ROWS / pixels_per_sample.max(1)).max(1)
}

/// The pool's window along one axis for output `o`: inputs `2o − 1 ..= 2o + 1` inside `0..n`.
pub(super) fn window(o: usize, n: usize) -> std::ops::Range<usize> {
    (2 * o).saturating_sub(1)..(2 * o + 2).min(n)
}

#[inline(never)]
pub(super) fn pool_relu_host(z: &[f32], d: Dims, relu: bool) -> Vec<f32> {
    let (ho, wo, c) = (d.h.div_ceil(2), d.w.div_ceil(2), d.c);
    let mut y = vec![0f32; d.b * ho * wo * c];
    y.par_chunks_mut(wo * c).enumerate().for_each(|(r, out)| {
        let (bi, oy) = (r / ho, r % ho);
        for ox in 0..wo {
            let o = &mut out[ox * c..(ox + 1) * c];
            o.fill(f32::NEG_INFINITY);
            for iy in window(oy, d.h) {
                for ix in window(ox, d.w) {
                    let q = ((bi * d.h + iy) * d.w + ix) * c;
                    for (m, v) in o.iter_mut().zip(&z[q..q + c]) {
                        // NaN wins, as in burn's max-pool.
                        if *v > *m || v.is_nan() {
                            *m = *v;
                        }
                    }
                }
            }
            if relu {
                for m in o.iter_mut() {
                    *m = m.max(0.0);
                }
            }
        }
    });
    y
}

#[inline(never)]
pub(super) fn pool_relu_backward_host(
    z: &[f32],
    d: Dims,
    y: &[f32],
    gy: &[f32],
    relu: bool,
) -> Vec<f32> {
    let (ho, wo, c) = (d.h.div_ceil(2), d.w.div_ceil(2), d.c);
    let per = d.h * d.w * c;
    let mut gz = vec![0f32; z.len()];
    let s = samples_per_tile(d.h * d.w);
    gz.par_chunks_mut(s * per).enumerate().for_each(|(t, g)| {
        for sb in 0..g.len() / per {
            let bi = t * s + sb;
            let g = &mut g[sb * per..(sb + 1) * per];
            let zs = &z[bi * per..(bi + 1) * per];
            for oy in 0..ho {
                for ox in 0..wo {
                    let o = ((bi * ho + oy) * wo + ox) * c;
                    for ch in 0..c {
                        let grad = gy[o + ch];
                        if grad == 0.0 || (relu && y[o + ch] <= 0.0) {
                            continue;
                        }
                        // The first maximum in row-major order (the last NaN, as burn's).
                        let mut best = usize::MAX;
                        let mut m = f32::NEG_INFINITY;
                        for iy in window(oy, d.h) {
                            for ix in window(ox, d.w) {
                                let q = (iy * d.w + ix) * c + ch;
                                if best == usize::MAX || zs[q] > m || zs[q].is_nan() {
                                    m = zs[q];
                                    best = q;
                                }
                            }
                        }
                        g[best] += grad;
                    }
                }
            }
        }
    });
    gz
}

/// `act(conv-transpose(x) + b)` with `w [Ci, 9·co]`: `[B, 2H, 2W, co]`. Output row `oy` takes
/// tap `ky` of input row `iy` where `oy = 2·iy − 1 + ky`.
#[inline(never)]
pub(super) fn deconv3x3_host(
    x: &[f32],
    d: Dims,
    w: &[f32],
    bias: &[f32],
    co: usize,
    relu: bool,
) -> Vec<f32> {
    let (ho, wo) = (2 * d.h, 2 * d.w);
    let (per_in, per_out) = (d.h * d.w, ho * wo * co);
    let s = samples_per_tile(per_in);
    let mut y = vec![0f32; d.b * per_out];
    y.par_chunks_mut(s * per_out)
        .enumerate()
        .for_each_init(Vec::new, |cols, (t, out)| {
            let n = out.len() / per_out;
            let rows = n * per_in;
            let x0 = t * s * per_in * d.c;
            cols.resize(rows * 9 * co, 0.0);
            gemm(
                cols,
                rows,
                9 * co,
                d.c,
                Mat::rows(&x[x0..x0 + rows * d.c], d.c),
                Mat::rows(w, 9 * co),
                false,
            );
            for sb in 0..n {
                for oy in 0..ho {
                    for ox in 0..wo {
                        let o = &mut out[sb * per_out + (oy * wo + ox) * co..][..co];
                        o.copy_from_slice(bias);
                        for ky in 0..3 {
                            let Some(iy) = tap_source(oy, ky, d.h) else {
                                continue;
                            };
                            for kx in 0..3 {
                                let Some(ix) = tap_source(ox, kx, d.w) else {
                                    continue;
                                };
                                let r = sb * per_in + iy * d.w + ix;
                                let tap = &cols[r * 9 * co + (ky * 3 + kx) * co..][..co];
                                for (v, t) in o.iter_mut().zip(tap) {
                                    *v += t;
                                }
                            }
                        }
                        if relu {
                            for v in o.iter_mut() {
                                *v = v.max(0.0);
                            }
                        }
                    }
                }
            }
        });
    y
}

/// The input row (or column) whose tap `k` lands on output `o` of a stride-2, pad-1
/// transposed conv over `n` inputs: `(o + 1 − k) / 2` when that is whole and inside.
pub(super) fn tap_source(o: usize, k: usize, n: usize) -> Option<usize> {
    let v = o as isize + 1 - k as isize;
    (v >= 0 && v % 2 == 0 && ((v / 2) as usize) < n).then_some((v / 2) as usize)
}

/// For input pixels `p0 .. p0 + rows` (of samples of `h × w` inputs), each tap's output
/// gradient: `dcols[r, (ky·3 + kx)·Co + co] = gz[b, 2·iy − 1 + ky, 2·ix − 1 + kx, co]`, 0 where
/// the tap falls outside.
#[inline(never)]
pub(super) fn deconv_gather(
    gz: &[f32],
    h: usize,
    w: usize,
    co: usize,
    p0: usize,
    rows: usize,
    dcols: &mut [f32],
) {
    let (ho, wo) = (2 * h, 2 * w);
    for r in 0..rows {
        let p = p0 + r;
        let (bi, yx) = (p / (h * w), p % (h * w));
        let (iy, ix) = (yx / w, yx % w);
        for ky in 0..3 {
            let oy = 2 * iy as isize - 1 + ky as isize;
            for kx in 0..3 {
                let ox = 2 * ix as isize - 1 + kx as isize;
                let dst = &mut dcols[r * 9 * co + (ky * 3 + kx) * co..][..co];
                if oy < 0 || oy >= ho as isize || ox < 0 || ox >= wo as isize {
                    dst.fill(0.0);
                } else {
                    let q = ((bi * ho + oy as usize) * wo + ox as usize) * co;
                    dst.copy_from_slice(&gz[q..q + co]);
                }
            }
        }
    }
}

/// The transposed conv's input gradient `[B, H, W, Ci]` from `gz [B, 2H, 2W, Co]`:
/// `dcols · wᵀ` per tile.
pub(super) fn deconv3x3_backward_input_host(
    gz: &[f32],
    dz: Dims,
    w: &[f32],
    ci: usize,
) -> Vec<f32> {
    let (h, wd, co) = (dz.h / 2, dz.w / 2, dz.c);
    let mut gx = vec![0f32; dz.b * h * wd * ci];
    gx.par_chunks_mut(ROWS * ci)
        .enumerate()
        .for_each_init(Vec::new, |dcols, (t, g)| {
            let rows = g.len() / ci;
            dcols.resize(rows * 9 * co, 0.0);
            deconv_gather(gz, h, wd, co, t * ROWS, rows, dcols);
            gemm(
                g,
                rows,
                ci,
                9 * co,
                Mat::rows(dcols, 9 * co),
                Mat::t(w, 9 * co),
                false,
            );
        });
    gx
}

/// The transposed conv's weight gradient `[Ci, 9·Co]`: `Σ_tiles xᵀ · dcols`.
pub(super) fn deconv3x3_weight_grad_host(x: &[f32], dx: Dims, gz: &[f32], co: usize) -> Vec<f32> {
    let ci = dx.c;
    let n = 9 * co;
    let partials: Vec<Vec<f32>> = x
        .par_chunks(GRAD_ROWS * ci)
        .enumerate()
        .map(|(t, xt)| {
            let rows = xt.len() / ci;
            let mut dcols = vec![0f32; rows * n];
            deconv_gather(gz, dx.h, dx.w, co, t * GRAD_ROWS, rows, &mut dcols);
            let mut part = vec![0f32; ci * n];
            gemm(
                &mut part,
                ci,
                n,
                rows,
                Mat::t(xt, ci),
                Mat::rows(&dcols, n),
                false,
            );
            part
        })
        .collect();
    sum_in_order(partials, ci * n)
}

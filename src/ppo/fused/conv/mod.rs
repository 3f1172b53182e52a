//! The gridnet's convolutions as fused burn operations on Flex, channels last (NHWC) from the
//! observation to the logits, each with its own backward pass (as `ppo::fused::dense`):
//!
//! - [`conv3x3`]: `z = conv 3×3 (pad 1, stride 1)(x) + b`, by tiles of im2col rows and one
//!   GEMM per tile;
//! - [`pool_relu`]: `y = act(max-pool 3 stride 2 pad 1 (z))`, act ReLU or the identity (the
//!   encoder's pool and the ReLU after it, in one pass; ReLU and max commute);
//! - [`deconv3x3`]: `y = act(conv-transpose 3×3 stride 2 pad 1 output-pad 1 (x) + b)`, one GEMM
//!   per tile of input pixels (x·W gives every pixel's 9 taps) and a gather of each output
//!   pixel's taps (at most four: the stride-2 kernel's sub-pixel phases).
//!
//! Why: burn's composed layers run NCHW, and Flex converts to and from NHWC inside every
//! convolution; with its max-pool, ReLU and their autodiff nodes that was about half of the
//! update (the profile in docs/benchmarks.md). Here nothing is transposed: the env's
//! observation is already NHWC, and weights are rearranged once per call (small).
//!
//! Threads and reproducibility: every kernel splits its work into tiles whose bounds depend on
//! the problem's size only, never on the number of threads, runs the tiles on rayon's pool
//! (each tile one single-threaded GEMM), and sums the weight and bias gradients' per-tile
//! partial sums in tile order. So a run gives the same bits at any `--threads`.
//!
//! Weights: `w` of [`conv3x3`] is `[9·Ci, Co]` with row `(ky·3 + kx)·Ci + ci` (burn's
//! `[Co, Ci, 3, 3]` permuted to `[3, 3, Ci, Co]`), `w` of [`deconv3x3`] `[Ci, 9·Co]` with column
//! `(ky·3 + kx)·Co + co` (burn's `[Ci, Co, 3, 3]` permuted to `[Ci, 3, 3, Co]`): the
//! rearrangement is burn's own (`permute`, `reshape`), so the gradients reach the modules'
//! parameters through burn's autodiff as before.

use super::{Mat, flex_f32, gemm, host_f32};
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::{
    Autodiff, Backend, Flex, TensorMetadata, backend_extension, tensor::FloatTensor,
};
use burn::prelude::*;
use rayon::prelude::*;

mod autodiff;
mod host;
use host::*;

/// The fused convolutions (Flex only; NHWC tensors).
#[backend_extension(Flex, Autodiff)]
pub trait ConvOps: Backend {
    /// `z [B, H, W, Co] = conv3×3(x [B, H, W, Ci]) + b`; `w` `[9·Ci, Co]`, `b` `[Co]`.
    fn conv3x3(
        x: FloatTensor<Self>,
        w: FloatTensor<Self>,
        b: FloatTensor<Self>,
    ) -> FloatTensor<Self>;
    /// The gradient at `x` `[B, H, W, Ci]` from the gradient `gz` at the output.
    fn conv3x3_backward_input(gz: FloatTensor<Self>, w: FloatTensor<Self>) -> FloatTensor<Self>;
    /// The gradient at `w` `[9·Ci, Co]`.
    fn conv3x3_backward_weight(x: FloatTensor<Self>, gz: FloatTensor<Self>) -> FloatTensor<Self>;
    /// `y [B, ⌈H/2⌉, ⌈W/2⌉, C] = act(max-pool 3/2/1 (z))`.
    fn pool_relu(z: FloatTensor<Self>, relu: bool) -> FloatTensor<Self>;
    /// The gradient at `z`: each output's gradient to its window's first maximum (as burn's
    /// and PyTorch's max-pool), none where the ReLU cut it.
    fn pool_relu_backward(
        z: FloatTensor<Self>,
        y: FloatTensor<Self>,
        gy: FloatTensor<Self>,
        relu: bool,
    ) -> FloatTensor<Self>;
    /// `y [B, 2H, 2W, Co] = act(conv-transpose 3×3/2/1/1 (x [B, H, W, Ci]) + b)`; `w`
    /// `[Ci, 9·Co]`.
    fn deconv3x3(
        x: FloatTensor<Self>,
        w: FloatTensor<Self>,
        b: FloatTensor<Self>,
        relu: bool,
    ) -> FloatTensor<Self>;
    /// The gradient at `x` from `gz` `[B, 2H, 2W, Co]`, the gradient before the activation.
    fn deconv3x3_backward_input(gz: FloatTensor<Self>, w: FloatTensor<Self>) -> FloatTensor<Self>;
    /// The gradient at `w` `[Ci, 9·Co]`.
    fn deconv3x3_backward_weight(x: FloatTensor<Self>, gz: FloatTensor<Self>) -> FloatTensor<Self>;
    /// `gy` where `y > 0`, else 0 (ReLU's backward from its output).
    fn relu_output_backward(y: FloatTensor<Self>, gy: FloatTensor<Self>) -> FloatTensor<Self>;
    /// The sum over every axis but the last (a bias's gradient), `[C]`.
    fn rows_sum(g: FloatTensor<Self>) -> FloatTensor<Self>;
}

// ---------------------------------------------------------------------------------------------
// Host kernels on f32 slices (NHWC, row-major), each checked against a naive loop in the tests.

// ---------------------------------------------------------------------------------------------
// Flex: the host kernels on the tensors' storage.

fn shape(t: &FloatTensor<Flex>) -> Vec<usize> {
    t.shape().to_vec()
}

impl ConvOps for Flex {
    fn conv3x3(
        x: FloatTensor<Self>,
        w: FloatTensor<Self>,
        b: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        let d = Dims::of(&shape(&x));
        let co = shape(&w)[1];
        let z = conv3x3_host(&host_f32(&x), d, &host_f32(&w), Some(&host_f32(&b)), co);
        flex_f32(z, vec![d.b, d.h, d.w, co])
    }

    fn conv3x3_backward_input(gz: FloatTensor<Self>, w: FloatTensor<Self>) -> FloatTensor<Self> {
        let dz = Dims::of(&shape(&gz));
        let [k, co] = [shape(&w)[0], shape(&w)[1]];
        let ci = k / 9;
        let wf = flip_weights(&host_f32(&w), ci, co);
        let gx = conv3x3_host(&host_f32(&gz), dz, &wf, None, ci);
        flex_f32(gx, vec![dz.b, dz.h, dz.w, ci])
    }

    fn conv3x3_backward_weight(x: FloatTensor<Self>, gz: FloatTensor<Self>) -> FloatTensor<Self> {
        let d = Dims::of(&shape(&x));
        let co = shape(&gz)[3];
        let gw = conv3x3_weight_grad_host(&host_f32(&x), d, &host_f32(&gz), co);
        flex_f32(gw, vec![9 * d.c, co])
    }

    fn pool_relu(z: FloatTensor<Self>, relu: bool) -> FloatTensor<Self> {
        let d = Dims::of(&shape(&z));
        let y = pool_relu_host(&host_f32(&z), d, relu);
        flex_f32(y, vec![d.b, d.h.div_ceil(2), d.w.div_ceil(2), d.c])
    }

    fn pool_relu_backward(
        z: FloatTensor<Self>,
        y: FloatTensor<Self>,
        gy: FloatTensor<Self>,
        relu: bool,
    ) -> FloatTensor<Self> {
        let s = shape(&z);
        let gz = pool_relu_backward_host(
            &host_f32(&z),
            Dims::of(&s),
            &host_f32(&y),
            &host_f32(&gy),
            relu,
        );
        flex_f32(gz, s)
    }

    fn deconv3x3(
        x: FloatTensor<Self>,
        w: FloatTensor<Self>,
        b: FloatTensor<Self>,
        relu: bool,
    ) -> FloatTensor<Self> {
        let d = Dims::of(&shape(&x));
        let co = shape(&b)[0];
        let y = deconv3x3_host(&host_f32(&x), d, &host_f32(&w), &host_f32(&b), co, relu);
        flex_f32(y, vec![d.b, 2 * d.h, 2 * d.w, co])
    }

    fn deconv3x3_backward_input(gz: FloatTensor<Self>, w: FloatTensor<Self>) -> FloatTensor<Self> {
        let dz = Dims::of(&shape(&gz));
        let ci = shape(&w)[0];
        let gx = deconv3x3_backward_input_host(&host_f32(&gz), dz, &host_f32(&w), ci);
        flex_f32(gx, vec![dz.b, dz.h / 2, dz.w / 2, ci])
    }

    fn deconv3x3_backward_weight(x: FloatTensor<Self>, gz: FloatTensor<Self>) -> FloatTensor<Self> {
        let d = Dims::of(&shape(&x));
        let co = shape(&gz)[3];
        let gw = deconv3x3_weight_grad_host(&host_f32(&x), d, &host_f32(&gz), co);
        flex_f32(gw, vec![d.c, 9 * co])
    }

    fn relu_output_backward(y: FloatTensor<Self>, gy: FloatTensor<Self>) -> FloatTensor<Self> {
        let s = shape(&gy);
        let (y, gy) = (host_f32(&y), host_f32(&gy));
        let g: Vec<f32> = y
            .iter()
            .zip(gy.iter())
            .map(|(y, g)| if *y > 0.0 { *g } else { 0.0 })
            .collect();
        flex_f32(g, s)
    }

    fn rows_sum(g: FloatTensor<Self>) -> FloatTensor<Self> {
        let c = *shape(&g).last().expect("a tensor with an axis");
        flex_f32(rows_sum_host(&host_f32(&g), c), vec![c])
    }
}

// ---------------------------------------------------------------------------------------------
// Autodiff: one node per fused operation.

// ---------------------------------------------------------------------------------------------
// burn tensors in and out (Flex devices: `gridnet` checks `is_flex` before it calls these).

type D = burn::backend::Dispatch;

/// `conv3×3(x) + b`, NHWC, with burn's conv weight `[Co, Ci, 3, 3]`.
pub fn conv3x3(x: Tensor<4>, weight: Tensor<4>, b: Tensor<1>) -> Tensor<4> {
    let [co, ci, _, _] = weight.dims();
    let w = weight.permute([2, 3, 1, 0]).reshape([9 * ci, co]);
    Tensor::from_dispatch(<D as ConvOps>::conv3x3(
        x.into_dispatch(),
        w.into_dispatch(),
        b.into_dispatch(),
    ))
}

/// Max-pool 3 stride 2 pad 1, then ReLU when `relu`, NHWC.
pub fn pool_relu(z: Tensor<4>, relu: bool) -> Tensor<4> {
    Tensor::from_dispatch(<D as ConvOps>::pool_relu(z.into_dispatch(), relu))
}

/// `act(conv-transpose 3×3 stride 2 pad 1 output-pad 1 (x) + b)`, NHWC, with burn's weight
/// `[Ci, Co, 3, 3]`.
pub fn deconv3x3(x: Tensor<4>, weight: Tensor<4>, b: Tensor<1>, relu: bool) -> Tensor<4> {
    let [ci, co, _, _] = weight.dims();
    let w = weight.permute([0, 2, 3, 1]).reshape([ci, 9 * co]);
    Tensor::from_dispatch(<D as ConvOps>::deconv3x3(
        x.into_dispatch(),
        w.into_dispatch(),
        b.into_dispatch(),
        relu,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ppo::fused::vals;
    use burn::nn::PaddingConfig2d;
    use burn::nn::conv::{Conv2dConfig, ConvTranspose2dConfig};
    use burn::nn::pool::MaxPool2dConfig;
    use burn::tensor::activation::relu;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn rand_vec(n: usize, rng: &mut impl Rng) -> Vec<f32> {
        (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect()
    }

    /// The naive formulas, straight from the definitions (NHWC; burn's weight layouts).
    fn naive_conv(x: &[f32], d: Dims, w: &[f32], b: &[f32], co: usize) -> Vec<f32> {
        let mut z = vec![0f32; d.pixels() * co];
        for bi in 0..d.b {
            for y in 0..d.h {
                for xx in 0..d.w {
                    for o in 0..co {
                        let mut s = b[o] as f64;
                        for ky in 0..3 {
                            for kx in 0..3 {
                                let (iy, ix) = (y as isize + ky - 1, xx as isize + kx - 1);
                                if iy < 0 || ix < 0 || iy >= d.h as isize || ix >= d.w as isize {
                                    continue;
                                }
                                for i in 0..d.c {
                                    let xv =
                                        x[((bi * d.h + iy as usize) * d.w + ix as usize) * d.c + i];
                                    let wv = w[((o * d.c + i) * 3 + ky as usize) * 3 + kx as usize];
                                    s += (xv * wv) as f64;
                                }
                            }
                        }
                        z[((bi * d.h + y) * d.w + xx) * co + o] = s as f32;
                    }
                }
            }
        }
        z
    }

    fn naive_deconv(x: &[f32], d: Dims, w: &[f32], b: &[f32], co: usize) -> Vec<f32> {
        let (ho, wo) = (2 * d.h, 2 * d.w);
        let mut y: Vec<f64> = (0..d.b * ho * wo * co).map(|i| b[i % co] as f64).collect();
        for bi in 0..d.b {
            for iy in 0..d.h {
                for ix in 0..d.w {
                    for i in 0..d.c {
                        let xv = x[((bi * d.h + iy) * d.w + ix) * d.c + i];
                        for ky in 0..3 {
                            for kx in 0..3 {
                                let (oy, ox) = (2 * iy as isize - 1 + ky, 2 * ix as isize - 1 + kx);
                                if oy < 0 || ox < 0 || oy >= ho as isize || ox >= wo as isize {
                                    continue;
                                }
                                for o in 0..co {
                                    let wv = w[((i * co + o) * 3 + ky as usize) * 3 + kx as usize];
                                    y[((bi * ho + oy as usize) * wo + ox as usize) * co + o] +=
                                        (xv * wv) as f64;
                                }
                            }
                        }
                    }
                }
            }
        }
        y.into_iter().map(|v| v as f32).collect()
    }

    fn close(a: &[f32], b: &[f32], tol: f32, what: &str) {
        assert_eq!(a.len(), b.len(), "{what}: lengths");
        for (i, (p, q)) in a.iter().zip(b).enumerate() {
            assert!(
                (p - q).abs() <= tol * p.abs().max(1.0),
                "{what}[{i}]: {p} vs {q}"
            );
        }
    }

    fn t4(v: &[f32], s: [usize; 4], device: &Device) -> Tensor<4> {
        Tensor::from_data(TensorData::new(v.to_vec(), s), device)
    }
    fn t1(v: &[f32], device: &Device) -> Tensor<1> {
        Tensor::from_data(TensorData::new(v.to_vec(), [v.len()]), device)
    }

    /// Values by the naive formulas, on odd sizes, batch 1 and tiles that split samples (a
    /// batch of 40 7×5 maps is 1 400 pixels: six tiles of 256, the last partial).
    #[test]
    fn the_kernels_match_the_naive_formulas() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let device = Device::flex();
        for (b, h, w, ci, co) in [
            (1, 1, 1, 2, 3),
            (1, 5, 3, 3, 4),
            (2, 4, 4, 27, 32),
            (40, 7, 5, 3, 5),
        ] {
            let d = Dims { b, h, w, c: ci };
            let x = rand_vec(d.pixels() * ci, &mut rng);
            let wc = rand_vec(co * ci * 9, &mut rng);
            let bias = rand_vec(co, &mut rng);
            let got = vals(conv3x3(
                t4(&x, [b, h, w, ci], &device),
                t4(&wc, [co, ci, 3, 3], &device),
                t1(&bias, &device),
            ));
            close(&naive_conv(&x, d, &wc, &bias, co), &got, 1e-5, "conv");
            let wt = rand_vec(ci * co * 9, &mut rng);
            let got = vals(deconv3x3(
                t4(&x, [b, h, w, ci], &device),
                t4(&wt, [ci, co, 3, 3], &device),
                t1(&bias, &device),
                false,
            ));
            close(&naive_deconv(&x, d, &wt, &bias, co), &got, 1e-5, "deconv");
        }
    }

    /// The encoder's and decoder's layers against burn's composed modules (NCHW Conv2d,
    /// MaxPool2d, ReLU, ConvTranspose2d): values and the gradients at the input, the weights
    /// and the biases, through a loss that weighs every output differently.
    #[test]
    fn fused_layers_match_burns_composed_layers_and_their_gradients() {
        let device = Device::flex().autodiff();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for (b, h, w, ci, co, act) in [
            (1, 3, 5, 2, 3, true),
            (3, 6, 4, 5, 4, false),
            (2, 8, 8, 27, 32, true),
        ] {
            let x = rand_vec(b * h * w * ci, &mut rng);
            let wc = rand_vec(co * ci * 9, &mut rng);
            let wt = rand_vec(ci * co * 9, &mut rng);
            let bias = rand_vec(co, &mut rng);
            let (ho, wo) = (h.div_ceil(2), w.div_ceil(2));
            let cpool = rand_vec(b * ho * wo * co, &mut rng);
            let cdec = rand_vec(b * 4 * h * w * co, &mut rng);
            let run = |fused: bool| {
                let xt = t4(&x, [b, h, w, ci], &device).require_grad();
                let wct = t4(&wc, [co, ci, 3, 3], &device).require_grad();
                let wtt = t4(&wt, [ci, co, 3, 3], &device).require_grad();
                let bt = t1(&bias, &device).require_grad();
                let (p, dd) = if fused {
                    let z = conv3x3(xt.clone(), wct.clone(), bt.clone());
                    (
                        pool_relu(z, act),
                        deconv3x3(xt.clone(), wtt.clone(), bt.clone(), act),
                    )
                } else {
                    let mut conv = Conv2dConfig::new([ci, co], [3, 3])
                        .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                        .init(&device);
                    conv.weight = burn::module::Param::from_tensor(wct.clone());
                    conv.bias = Some(burn::module::Param::from_tensor(bt.clone()));
                    let pool = MaxPool2dConfig::new([3, 3])
                        .with_strides([2, 2])
                        .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                        .init();
                    let mut tc = ConvTranspose2dConfig::new([ci, co], [3, 3])
                        .with_stride([2, 2])
                        .with_padding([1, 1])
                        .with_padding_out([1, 1])
                        .init(&device);
                    tc.weight = burn::module::Param::from_tensor(wtt.clone());
                    tc.bias = Some(burn::module::Param::from_tensor(bt.clone()));
                    let nchw = xt.clone().permute([0, 3, 1, 2]);
                    let mut p = pool.forward(conv.forward(nchw.clone()));
                    let mut dd = tc.forward(nchw);
                    if act {
                        p = relu(p);
                        dd = relu(dd);
                    }
                    (p.permute([0, 2, 3, 1]), dd.permute([0, 2, 3, 1]))
                };
                let (pv, dv) = (vals(p.clone().detach()), vals(dd.clone().detach()));
                let loss = (p * t4(&cpool, [b, ho, wo, co], &device)).sum()
                    + (dd * t4(&cdec, [b, 2 * h, 2 * w, co], &device)).sum();
                let g = loss.backward();
                [
                    pv,
                    dv,
                    vals(xt.grad(&g).unwrap()),
                    vals(wct.grad(&g).unwrap()),
                    vals(wtt.grad(&g).unwrap()),
                    vals(bt.grad(&g).unwrap()),
                ]
            };
            let (want, got) = (run(false), run(true));
            for (what, (a, b)) in ["pool", "deconv", "dx", "d conv w", "d deconv w", "db"]
                .iter()
                .zip(want.iter().zip(&got))
            {
                close(a, b, 1e-4, what);
            }
            assert!(got[2].iter().any(|v| *v != 0.0) && got[3].iter().any(|v| *v != 0.0));
        }
    }

    /// Ties go to the window's first maximum (a constant map: every window ties), as burn's
    /// max-pool sends them.
    #[test]
    fn pool_ties_go_to_the_first_maximum() {
        let d = Dims {
            b: 1,
            h: 4,
            w: 4,
            c: 1,
        };
        let z = vec![1.0f32; 16];
        let y = pool_relu_host(&z, d, false);
        assert_eq!(y, vec![1.0; 4]);
        let gz = pool_relu_backward_host(&z, d, &y, &[1.0, 2.0, 3.0, 4.0], false);
        // Windows start at rows/cols 0, 1, 1 … : outputs (0,0)→(0,0), (0,1)→(0,1), (1,0)→(1,0), (1,1)→(1,1).
        let mut want = vec![0f32; 16];
        want[0] = 1.0;
        want[1] = 2.0;
        want[4] = 3.0;
        want[5] = 4.0;
        assert_eq!(gz, want);
    }

    /// The same bits whatever the size of rayon's pool.
    #[test]
    fn the_gradients_do_not_depend_on_the_number_of_threads() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let d = Dims {
            b: 70,
            h: 8,
            w: 8,
            c: 5,
        };
        let x = rand_vec(d.pixels() * d.c, &mut rng);
        let gz = rand_vec(d.pixels() * 6, &mut rng);
        let half = Dims { b: 35, ..d };
        let gzd = rand_vec(half.pixels() * 4 * 6, &mut rng);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let gw = conv3x3_weight_grad_host(&x, d, &gz, 6);
                let gb = rows_sum_host(&gz, 6);
                let gd = deconv3x3_weight_grad_host(&x[..half.pixels() * 5], half, &gzd, 6);
                (gw, gb, gd)
            })
        };
        let one = run(1);
        assert_eq!(one, run(2));
        assert_eq!(one, run(3));
    }
}

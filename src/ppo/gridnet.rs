//! The gridnet actor-critic of gym-microrts' reference agent (`ppo_gridnet`), on burn, and the
//! masked multi-discrete policy it feeds: per map cell 7 categorical components (78 logits),
//! invalid values masked out of the softmax and out of the entropy.
//!
//! On 16×16 it is exactly the reference (838 191 parameters). Encoder: 4 × [Conv 3×3 pad 1 →
//! MaxPool 3 stride 2 pad 1 → ReLU] over 27 → 32 → 64 → 128 → 256 channels (no ReLU after the
//! last). Actor: 4 × ConvTranspose 3×3 stride 2 pad 1 output-pad 1, 256 → 128 → 64 → 32 → 78,
//! ReLU between. Critic: Flatten → Linear(·, 128) → ReLU → Linear(128, 1). Orthogonal
//! initialization (gain √2, the critic's last layer 1), zero biases, from pgae's seeded
//! generator.
//!
//! Other maps get the depth that fits them ([`GridnetShape::for_map`]): `levels` =
//! min(4, ⌊log2(min side)⌋) conv + pool levels with the first `levels` of the channel counts
//! 32, 64, 128, 256 (the decoder mirrors them back to 78), and each side padded only to the
//! next multiple of 2^levels. So 8×8 has three levels (27 → 32 → 64 → 128, a 1×1 bottleneck),
//! no padding and 231 599 parameters; 10×10 and 12×12 three levels padded to 16×16 (280 751);
//! 24×24 four levels padded to 32×32 (936 495). An empty padded cell is all zeros (unlike an
//! empty map cell, whose zero values are one-hot) and its logits are cropped away.
//!
//! The agent (`ppo::agent`) builds this for [`super::model::ActionKind::Gridnet`]; the rollout
//! buffer keeps each sample's mask (one byte per entry) for the update.

use super::model::orthogonal;
use burn::module::{Module, Param};
use burn::nn::conv::{Conv2d, Conv2dConfig, ConvTranspose2d, ConvTranspose2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{Linear, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::{log_softmax, relu};
use rand::Rng;

use crate::env::microrts_space::{ACTION_COMPONENTS, MASK_DIM, OBS_CHANNELS};

/// The channel counts of the encoder's levels (the reference's four).
pub const LEVEL_CHANNELS: [usize; 4] = [32, 64, 128, 256];

/// The shape of the gridnet for one map: its depth and the padded sides.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GridnetShape {
    pub height: usize,
    pub width: usize,
    /// Conv + pool levels of the encoder (and transposed convs of the decoder).
    pub levels: usize,
    /// The sides the network sees: each padded to the next multiple of 2^levels.
    pub padded: [usize; 2],
}

impl GridnetShape {
    /// The network for an `height × width` map: min(4, ⌊log2(min side)⌋) levels (at least one),
    /// the least padding that depth needs.
    pub fn for_map(height: usize, width: usize) -> Self {
        let side = height.min(width).max(2);
        let levels = (usize::BITS - 1 - side.leading_zeros()).clamp(1, 4) as usize;
        let unit = 1 << levels;
        let pad = |x: usize| x.max(1).div_ceil(unit) * unit;
        Self {
            height,
            width,
            levels,
            padded: [pad(height), pad(width)],
        }
    }

    /// Channels from the input to the bottleneck (`levels + 1` numbers).
    pub fn encoder_channels(&self) -> Vec<usize> {
        let mut c = vec![OBS_CHANNELS];
        c.extend_from_slice(&LEVEL_CHANNELS[..self.levels]);
        c
    }

    /// The decoder's channels, the encoder's mirrored from the bottleneck back to the 78
    /// logits per cell (`levels + 1` numbers).
    pub fn decoder_channels(&self) -> Vec<usize> {
        let mut c: Vec<usize> = self.encoder_channels()[1..].iter().rev().copied().collect();
        c.push(MASK_DIM);
        c
    }

    /// Inputs of the critic's first layer: the bottleneck flattened.
    pub fn bottleneck_len(&self) -> usize {
        let unit = 1 << self.levels;
        LEVEL_CHANNELS[self.levels - 1] * (self.padded[0] / unit) * (self.padded[1] / unit)
    }

    /// In words, as checkpoints record it and the docs list it, e.g. `gridnet 8×8: 3 levels
    /// 27-32-64-128, no padding`.
    pub fn describe(&self) -> String {
        let chans: Vec<String> = self
            .encoder_channels()
            .iter()
            .map(|c| c.to_string())
            .collect();
        let pad = if self.padded == [self.height, self.width] {
            "no padding".to_string()
        } else {
            format!("padded to {}×{}", self.padded[0], self.padded[1])
        };
        format!(
            "gridnet {}×{}: {} levels {}, {pad}",
            self.height,
            self.width,
            self.levels,
            chans.join("-")
        )
    }
}

#[derive(Module, Debug)]
pub struct Gridnet {
    pub encoder: Vec<Conv2d>,
    pub pool: MaxPool2d,
    pub decoder: Vec<ConvTranspose2d>,
    pub critic_hidden: Linear,
    pub critic_out: Linear,
    /// Map height and width, and the padded ones (multiples of 2^levels).
    pub size: [usize; 4],
}

fn ortho_param(
    dims: [usize; 4],
    gain: f32,
    rng: &mut impl Rng,
    device: &Device,
) -> Param<Tensor<4>> {
    let rest = dims[1] * dims[2] * dims[3];
    let w = orthogonal(dims[0], rest, gain, rng);
    Param::from_tensor(Tensor::from_data(TensorData::new(w, dims), device))
}

fn linear(d_in: usize, d_out: usize, gain: f32, rng: &mut impl Rng, device: &Device) -> Linear {
    let w = orthogonal(d_in, d_out, gain, rng);
    Linear {
        weight: Param::from_tensor(Tensor::from_data(TensorData::new(w, [d_in, d_out]), device)),
        bias: Some(Param::from_tensor(Tensor::zeros([d_out], device))),
    }
}

impl Gridnet {
    /// The network for an `height × width` map ([`GridnetShape::for_map`]).
    pub fn new(height: usize, width: usize, rng: &mut impl Rng, device: &Device) -> Self {
        let shape = GridnetShape::for_map(height, width);
        let [hp, wp] = shape.padded;
        let gain = std::f32::consts::SQRT_2;
        let chans = shape.encoder_channels();
        let encoder = chans
            .windows(2)
            .map(|c| {
                let mut conv = Conv2dConfig::new([c[0], c[1]], [3, 3])
                    .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                    .init(device);
                conv.weight = ortho_param([c[1], c[0], 3, 3], gain, rng, device);
                conv.bias = Some(Param::from_tensor(Tensor::zeros([c[1]], device)));
                conv
            })
            .collect();
        let decoder = shape
            .decoder_channels()
            .windows(2)
            .map(|c| {
                let mut t = ConvTranspose2dConfig::new([c[0], c[1]], [3, 3])
                    .with_stride([2, 2])
                    .with_padding([1, 1])
                    .with_padding_out([1, 1])
                    .init(device);
                // torch and burn both store [in, out, k, k]; torch's orthogonal_ flattens
                // it to in × (out·k·k).
                t.weight = ortho_param([c[0], c[1], 3, 3], gain, rng, device);
                t.bias = Some(Param::from_tensor(Tensor::zeros([c[1]], device)));
                t
            })
            .collect();
        Gridnet {
            encoder,
            pool: MaxPool2dConfig::new([3, 3])
                .with_strides([2, 2])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(),
            decoder,
            critic_hidden: linear(shape.bottleneck_len(), 128, gain, rng, device),
            critic_out: linear(128, 1, 1.0, rng, device),
            size: [height, width, hp, wp],
        }
    }

    /// The shape this network was built for.
    pub fn shape(&self) -> GridnetShape {
        GridnetShape::for_map(self.size[0], self.size[1])
    }

    pub fn num_params(&self) -> usize {
        Module::num_params(self)
    }

    /// Whether this device runs the fused NHWC convolutions (`ppo::fused::conv`, Flex
    /// natively); elsewhere burn's composed NCHW modules (the reference they are tested
    /// against).
    fn fused(device: &Device) -> bool {
        #[cfg(not(target_arch = "wasm32"))]
        {
            super::fused::is_flex(device)
        }
        #[cfg(target_arch = "wasm32")]
        {
            let _ = device;
            false
        }
    }

    /// `obs` `[B, H, W, 27]` zero-padded to the network's sides.
    fn pad(&self, x: Tensor<4>) -> Tensor<4> {
        let [h, w, hp, wp] = self.size;
        if (hp, wp) == (h, w) {
            return x;
        }
        let [b, _, _, c] = x.dims();
        let padded = Tensor::zeros([b, hp, wp, c], &x.device());
        padded.slice_assign([0..b, 0..h, 0..w, 0..c], x)
    }

    /// The encoder's output `[B, H'/2^levels, W'/2^levels, C]` (channels last) on the fused
    /// path, `[B, C, H'/2^levels, W'/2^levels]` on the composed one, for `obs` `[B, H, W, 27]`
    /// (channels last, as the env gives it).
    fn encode(&self, obs: Tensor<4>) -> Tensor<4> {
        let last = self.encoder.len() - 1;
        #[cfg(not(target_arch = "wasm32"))]
        if Self::fused(&obs.device()) {
            use super::fused::conv;
            let mut x = self.pad(obs);
            for (i, c) in self.encoder.iter().enumerate() {
                let bias = c
                    .bias
                    .as_ref()
                    .expect("the gridnet's convs have biases")
                    .val();
                x = conv::pool_relu(conv::conv3x3(x, c.weight.val(), bias), i < last);
            }
            return x;
        }
        let mut x = self.pad(obs).permute([0, 3, 1, 2]);
        for (i, conv) in self.encoder.iter().enumerate() {
            x = self.pool.forward(conv.forward(x));
            if i < last {
                x = relu(x);
            }
        }
        x
    }

    /// The critic on the encoder's output (flattened channels first, as the reference).
    fn critic(&self, z: Tensor<4>, nhwc: bool) -> Tensor<1> {
        let z = if nhwc { z.permute([0, 3, 1, 2]) } else { z };
        let v = relu(self.critic_hidden.forward(z.flatten::<2>(1, 3)));
        self.critic_out.forward(v).flatten::<1>(0, 1)
    }

    /// V(s) `[B]` alone (the decoder is skipped).
    pub fn value(&self, obs: Tensor<4>) -> Tensor<1> {
        let nhwc = Self::fused(&obs.device());
        self.critic(self.encode(obs), nhwc)
    }

    /// `obs` `[B, H, W, 27]` (channels last, as the env gives it) → logits `[B, H·W, 78]`
    /// and values `[B]`.
    pub fn forward(&self, obs: Tensor<4>) -> (Tensor<3>, Tensor<1>) {
        let [h, w, _, _] = self.size;
        let b = obs.dims()[0];
        let nhwc = Self::fused(&obs.device());
        let mut x = self.encode(obs);
        let value = self.critic(x.clone(), nhwc);
        let last = self.decoder.len() - 1;
        #[cfg(not(target_arch = "wasm32"))]
        if nhwc {
            use super::fused::conv;
            for (i, t) in self.decoder.iter().enumerate() {
                let bias = t
                    .bias
                    .as_ref()
                    .expect("the gridnet's deconvs have biases")
                    .val();
                x = conv::deconv3x3(x, t.weight.val(), bias, i < last);
            }
            let logits = x
                .slice([0..b, 0..h, 0..w, 0..MASK_DIM])
                .reshape([b, h * w, MASK_DIM]);
            return (logits, value);
        }
        for (i, t) in self.decoder.iter().enumerate() {
            x = t.forward(x);
            if i < last {
                x = relu(x);
            }
        }
        let logits = x
            .slice([0..b, 0..MASK_DIM, 0..h, 0..w])
            .permute([0, 2, 3, 1])
            .reshape([b, h * w, MASK_DIM]);
        (logits, value)
    }
}

/// log π(a|s) (summed over cells and components) and the masked entropy (summed likewise),
/// both `[B]`, of the masked multi-discrete policy: `logits` and `mask` (1 valid, 0 not)
/// `[B, C, 78]`, `actions` `[B, C, 7]` (component values). Masked logits are set to −1e8
/// before each component's softmax (a cell with nothing valid is uniform: its log-prob is a
/// constant that cancels in the PPO ratio); masked entries add nothing to the entropy.
///
/// On Flex devices this is one fused operation (`ppo::fused::masked`); elsewhere burn's composed
/// operations ([`masked_log_prob_entropy_composed`], the reference it is tested against).
pub fn masked_log_prob_entropy(
    logits: Tensor<3>,
    mask: Tensor<3>,
    actions: Tensor<3, Int>,
) -> (Tensor<1>, Tensor<1>) {
    if super::fused::is_flex(&logits.device()) {
        return super::fused::masked::masked_head(logits, mask, actions.float());
    }
    masked_log_prob_entropy_composed(logits, mask, actions)
}

/// [`masked_log_prob_entropy`] from burn's own operations.
pub fn masked_log_prob_entropy_composed(
    logits: Tensor<3>,
    mask: Tensor<3>,
    actions: Tensor<3, Int>,
) -> (Tensor<1>, Tensor<1>) {
    let [b, c, _] = logits.dims();
    let invalid = mask.clone().lower_equal_elem(0.5);
    let logits = logits.mask_fill(invalid, -1e8);
    let mut logp: Option<Tensor<3>> = None;
    let mut ent: Option<Tensor<3>> = None;
    let mut off = 0;
    for (k, n) in ACTION_COMPONENTS.into_iter().enumerate() {
        let lp = log_softmax(logits.clone().slice([0..b, 0..c, off..off + n]), 2);
        let m = mask.clone().slice([0..b, 0..c, off..off + n]);
        let a = actions.clone().slice([0..b, 0..c, k..k + 1]);
        let chosen = lp.clone().gather(2, a);
        let e = (lp.clone().exp() * lp * m).sum_dim(2).neg();
        logp = Some(match logp {
            Some(s) => s + chosen,
            None => chosen,
        });
        ent = Some(match ent {
            Some(s) => s + e,
            None => e,
        });
        off += n;
    }
    let sum = |t: Tensor<3>| t.sum_dim(1).flatten::<1>(0, 2);
    (
        sum(logp.expect("7 components")),
        sum(ent.expect("7 components")),
    )
}

/// Samples one action per cell from the masked policy on the host: `logits` and `mask`
/// `[C × 78]` of one env, `out` `[C × 7]`. Returns log π(a|s) summed over cells and
/// components (as [`masked_log_prob_entropy`] computes it). Cells or components with nothing
/// valid sample uniformly (as the −1e8 softmax does). `deterministic` takes each component's
/// most likely valid value instead (no random numbers drawn).
pub fn sample_masked(
    logits: &[f32],
    mask: &[u8],
    rng: &mut impl Rng,
    deterministic: bool,
    out: &mut [f32],
) -> f64 {
    let cells = logits.len() / MASK_DIM;
    let mut total = 0.0f64;
    let mut w = [0f64; 49];
    for cell in 0..cells {
        let l = &logits[cell * MASK_DIM..][..MASK_DIM];
        let m = &mask[cell * MASK_DIM..][..MASK_DIM];
        let mut off = 0;
        for (k, n) in ACTION_COMPONENTS.into_iter().enumerate() {
            let any = m[off..off + n].iter().any(|x| *x != 0);
            let max = (0..n)
                .filter(|&i| m[off + i] != 0)
                .map(|i| l[off + i] as f64)
                .fold(f64::NEG_INFINITY, f64::max);
            let mut z = 0.0;
            for i in 0..n {
                w[i] = if !any {
                    1.0
                } else if m[off + i] != 0 {
                    (l[off + i] as f64 - max).exp()
                } else {
                    0.0
                };
                z += w[i];
            }
            let mut pick = n - 1;
            if deterministic {
                pick = (0..n).fold(0, |best, i| if w[i] > w[best] { i } else { best });
            } else {
                let mut u = rng.random::<f64>() * z;
                for (i, wi) in w[..n].iter().enumerate() {
                    if *wi > 0.0 && u < *wi {
                        pick = i;
                        break;
                    }
                    u -= wi;
                }
                if w[pick] == 0.0 {
                    pick = (0..n).rev().find(|&i| w[i] > 0.0).unwrap_or(0);
                }
            }
            out[cell * ACTION_COMPONENTS.len() + k] = pick as f32;
            total += (w[pick] / z).ln();
            off += n;
        }
    }
    total
}

/// Synthetic gridnet inputs for benchmarks and tests: `samples` observations of `cells` cells,
/// each cell one-hot in each of its five planes as the env gives them (a random valid-looking
/// board), and action masks with about a third of the values valid.
#[doc(hidden)]
pub fn random_inputs(rng: &mut impl Rng, samples: usize, cells: usize) -> (Vec<f32>, Vec<u8>) {
    let mut obs = vec![0f32; samples * cells * OBS_CHANNELS];
    for cell in obs.chunks_mut(OBS_CHANNELS) {
        for (from, n) in [(0, 5), (5, 5), (10, 3), (13, 8), (21, 6)] {
            cell[from + rng.random_range(0..n)] = 1.0;
        }
    }
    let masks = (0..samples * cells * MASK_DIM)
        .map(|_| rng.random_bool(0.35) as u8)
        .collect();
    (obs, masks)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn device() -> Device {
        Device::flex()
    }

    #[test]
    fn the_reference_network_has_838191_parameters_on_16x16() {
        // gym-microrts' ppo_gridnet Agent: 838 191 parameters (counted by hand: convs
        // 7 808 + 18 496 + 73 856 + 295 168, deconvs 295 040 + 73 792 + 18 464 + 22 542,
        // critic 32 896 + 129).
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let net = Gridnet::new(16, 16, &mut rng, &device());
        assert_eq!(net.num_params(), 838_191);
        let (logits, v) = net.forward(Tensor::zeros([2, 16, 16, OBS_CHANNELS], &device()));
        assert_eq!(logits.dims(), [2, 256, MASK_DIM]);
        assert_eq!(v.dims(), [2]);
    }

    #[test]
    fn each_map_gets_the_depth_and_padding_that_fit_it() {
        // Counted by hand from the layer sizes (conv 3×3: in·out·9 + out; critic
        // bottleneck·128 + 128, then 129): 8×8 has convs 7 808 + 18 496 + 73 856, deconvs
        // 73 792 + 18 464 + 22 542, critic 16 512 + 129; 10×10 and 12×12 the same layers with a
        // 2×2 bottleneck (critic 65 664); 24×24 the reference layers with a 2×2 bottleneck
        // (critic 131 200); 4×4 two levels (7 808 + 18 496, 18 464 + 22 542, 8 320 + 129).
        let cases = [
            ((8, 8), 3, [8, 8], 231_599),
            ((10, 10), 3, [16, 16], 280_751),
            ((12, 12), 3, [16, 16], 280_751),
            ((16, 16), 4, [16, 16], 838_191),
            ((24, 24), 4, [32, 32], 936_495),
            ((4, 4), 2, [4, 4], 75_759),
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for ((h, w), levels, padded, params) in cases {
            let shape = GridnetShape::for_map(h, w);
            assert_eq!((shape.levels, shape.padded), (levels, padded), "{h}x{w}");
            let net = Gridnet::new(h, w, &mut rng, &device());
            assert_eq!(net.num_params(), params, "{h}x{w}");
            let (logits, v) = net.forward(Tensor::ones([3, h, w, OBS_CHANNELS], &device()));
            assert_eq!(logits.dims(), [3, h * w, MASK_DIM], "{h}x{w}");
            assert_eq!(v.dims(), [3]);
            let data: Vec<f32> = logits
                .into_data()
                .convert::<f32>()
                .try_into_vec::<f32>()
                .unwrap();
            assert!(data.iter().all(|x| x.is_finite()));
        }
        assert_eq!(
            GridnetShape::for_map(8, 8).describe(),
            "gridnet 8×8: 3 levels 27-32-64-128, no padding"
        );
        assert_eq!(
            GridnetShape::for_map(10, 10).describe(),
            "gridnet 10×10: 3 levels 27-32-64-128, padded to 16×16"
        );
    }

    /// The whole network on the fused NHWC path (Flex) against burn's composed NCHW modules
    /// (ndarray), built from the same seed: logits, values and every parameter's gradient, on
    /// a map without padding (8×8), one padded with a 2×2 bottleneck (12×12, where the
    /// critic's flattening order matters) and an odd one (5×7).
    #[test]
    #[allow(deprecated)] // Device::ndarray: a backend without the fused path, as the reference
    fn the_fused_network_matches_the_composed_one_and_its_gradients() {
        use crate::ppo::fused::vals;
        use burn::module::{ModuleVisitor, Param};
        struct Grads<'a>(&'a burn::tensor::Gradients, Vec<Vec<f32>>);
        impl ModuleVisitor for Grads<'_> {
            fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
                let g = p
                    .val()
                    .grad(self.0)
                    .expect("every parameter gets a gradient");
                self.1.push(vals(g));
            }
        }
        for (h, w) in [(8, 8), (12, 12), (5, 7)] {
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            let b = 3;
            let obs: Vec<f32> = (0..b * h * w * OBS_CHANNELS)
                .map(|_| rng.random_bool(0.2) as u8 as f32)
                .collect();
            let weights: Vec<f32> = (0..b * h * w * MASK_DIM)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let run = |device: Device| {
                let net = Gridnet::new(h, w, &mut ChaCha8Rng::seed_from_u64(4), &device);
                let x = Tensor::<4>::from_data(
                    TensorData::new(obs.clone(), [b, h, w, OBS_CHANNELS]),
                    &device,
                );
                let (logits, v) = net.forward(x);
                let c = Tensor::<3>::from_data(
                    TensorData::new(weights.clone(), [b, h * w, MASK_DIM]),
                    &device,
                );
                let loss = (logits.clone() * c).sum() + (v.clone() * v.clone()).sum();
                let g = loss.backward();
                let mut grads = Grads(&g, Vec::new());
                net.visit(&mut grads);
                (vals(logits), vals(v), grads.1)
            };
            let want = run(Device::ndarray().autodiff());
            let got = run(Device::flex().autodiff());
            let close = |a: &[f32], b: &[f32], what: &str| {
                assert_eq!(a.len(), b.len(), "{h}×{w} {what}");
                let scale = a.iter().fold(0f32, |m, v| m.max(v.abs())).max(1e-3);
                for (i, (p, q)) in a.iter().zip(b).enumerate() {
                    assert!(
                        (p - q).abs() <= 1e-4 * scale,
                        "{h}×{w} {what}[{i}]: {p} vs {q}"
                    );
                }
            };
            close(&want.0, &got.0, "logits");
            close(&want.1, &got.1, "values");
            assert_eq!(want.2.len(), got.2.len());
            for (i, (a, b)) in want.2.iter().zip(&got.2).enumerate() {
                close(a, b, &format!("gradient of parameter {i}"));
            }
        }
    }

    /// On a map that needs no padding, every cell's logits depend on the observation (no cell
    /// is cut off by cropping), and the output is not the padded network's: a change in the
    /// last cell reaches the first cell's logits through the 1×1 bottleneck.
    #[test]
    fn the_8x8_network_sees_the_whole_map() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let net = Gridnet::new(8, 8, &mut rng, &device());
        let mut obs = vec![0f32; 8 * 8 * OBS_CHANNELS];
        let run = |obs: &[f32]| -> Vec<f32> {
            let x = Tensor::<4>::from_data(
                TensorData::new(obs.to_vec(), [1, 8, 8, OBS_CHANNELS]),
                &device(),
            );
            net.forward(x)
                .0
                .into_data()
                .convert::<f32>()
                .try_into_vec::<f32>()
                .unwrap()
        };
        let before = run(&obs);
        obs[(63 * OBS_CHANNELS)..][..OBS_CHANNELS].fill(1.0);
        let after = run(&obs);
        assert!(
            (0..MASK_DIM).any(|i| (before[i] - after[i]).abs() > 1e-6),
            "cell 0 does not see cell 63"
        );
    }

    /// The naive per-cell formula: Σ_cells Σ_components log softmax over the valid values,
    /// and −Σ p·log p over the valid values.
    fn naive(logits: &[f32], mask: &[u8], actions: &[f32]) -> (f64, f64) {
        let cells = logits.len() / MASK_DIM;
        let (mut lp, mut ent) = (0.0, 0.0);
        for c in 0..cells {
            let mut off = 0;
            for (k, n) in ACTION_COMPONENTS.into_iter().enumerate() {
                let idx: Vec<usize> = (0..n).filter(|i| mask[c * 78 + off + i] != 0).collect();
                let z: f64 = idx
                    .iter()
                    .map(|i| (logits[c * 78 + off + i] as f64).exp())
                    .sum();
                let a = actions[c * 7 + k] as usize;
                lp += if idx.is_empty() {
                    -(n as f64).ln() // all masked: uniform
                } else {
                    logits[c * 78 + off + a] as f64 - z.ln()
                };
                for i in &idx {
                    let p = (logits[c * 78 + off + i] as f64).exp() / z;
                    ent -= p * p.ln();
                }
                off += n;
            }
        }
        (lp, ent)
    }

    #[test]
    fn masked_log_prob_and_entropy_match_the_naive_formula() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let (b, cells) = (3, 5);
        let logits: Vec<f32> = (0..b * cells * 78)
            .map(|_| rng.random_range(-2.0..2.0))
            .collect();
        let mut mask: Vec<u8> = (0..b * cells * 78)
            .map(|_| rng.random_bool(0.6) as u8)
            .collect();
        // Cell 0 of env 0 has nothing valid (no unit): uniform, no entropy.
        mask[..78].fill(0);
        let mut actions = vec![0f32; b * cells * 7];
        for e in 0..b {
            let lp = sample_masked(
                &logits[e * cells * 78..][..cells * 78],
                &mask[e * cells * 78..][..cells * 78],
                &mut rng,
                false,
                &mut actions[e * cells * 7..][..cells * 7],
            );
            let (want, _) = naive(
                &logits[e * cells * 78..][..cells * 78],
                &mask[e * cells * 78..][..cells * 78],
                &actions[e * cells * 7..][..cells * 7],
            );
            assert!((lp - want).abs() < 1e-6, "sampler log-prob {lp} vs {want}");
        }
        let d = device();
        let t = |v: &[f32]| Tensor::<3>::from_data(TensorData::new(v.to_vec(), [b, cells, 78]), &d);
        let maskf: Vec<f32> = mask.iter().map(|x| *x as f32).collect();
        let acts_i: Vec<i32> = actions.iter().map(|a| *a as i32).collect();
        let acts = Tensor::<3, Int>::from_data(TensorData::new(acts_i, [b, cells, 7]), &d);
        let (lp, ent) = masked_log_prob_entropy(t(&logits), t(&maskf), acts);
        let lp: Vec<f32> = lp
            .into_data()
            .convert::<f32>()
            .try_into_vec::<f32>()
            .unwrap();
        let ent: Vec<f32> = ent
            .into_data()
            .convert::<f32>()
            .try_into_vec::<f32>()
            .unwrap();
        for e in 0..b {
            let (wl, we) = naive(
                &logits[e * cells * 78..][..cells * 78],
                &mask[e * cells * 78..][..cells * 78],
                &actions[e * cells * 7..][..cells * 7],
            );
            assert!(
                (lp[e] as f64 - wl).abs() < 1e-3,
                "env {e}: log-prob {} vs {wl}",
                lp[e]
            );
            assert!(
                (ent[e] as f64 - we).abs() < 1e-3,
                "env {e}: entropy {} vs {we}",
                ent[e]
            );
        }
    }

    #[test]
    fn sampling_never_picks_a_masked_value_and_follows_the_softmax() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut logits = vec![0f32; 78];
        let mut mask = vec![0u8; 78];
        // Action type: values 0, 2, 5 valid with logits 0, 1, 2.
        for (i, l) in [(0, 0.0), (2, 1.0), (5, 2.0)] {
            mask[i] = 1;
            logits[i] = l;
        }
        logits[1] = 50.0; // masked: must never be chosen despite its logit
        let mut counts = [0usize; 6];
        let mut out = [0f32; 7];
        let draws = 20_000;
        for _ in 0..draws {
            sample_masked(&logits, &mask, &mut rng, false, &mut out);
            counts[out[0] as usize] += 1;
        }
        assert_eq!(counts[1] + counts[3] + counts[4], 0, "{counts:?}");
        // The mode is the most likely valid value, not the masked one with logit 50.
        sample_masked(&logits, &mask, &mut rng, true, &mut out);
        assert_eq!(out[0], 5.0);
        let z = 1.0 + 1f64.exp() + 2f64.exp();
        for (i, l) in [(0, 0.0f64), (2, 1.0), (5, 2.0)] {
            let p = l.exp() / z;
            let f = counts[i] as f64 / draws as f64;
            // 5 standard errors.
            assert!(
                (f - p).abs() < 5.0 * (p * (1.0 - p) / draws as f64).sqrt(),
                "{i}: {f} vs {p}"
            );
        }
    }
}

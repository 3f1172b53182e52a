//! Adam with one fused pass per parameter tensor: the same algorithm, hyperparameters and
//! state (`burn::optim::AdamState`, so checkpoints are read and written as with burn's
//! `Adam`) as burn's, with the moment updates, bias correction and parameter step done in one
//! loop over the tensor's storage on Flex instead of about a dozen tensor operations.
//!
//! ```text
//! m ← β₁m + (1 − β₁)g      v ← β₂v + (1 − β₂)g²
//! θ ← θ − lr·√(1 − β₂ᵗ)/(1 − β₁ᵗ) · m / (√v + ε·√(1 − β₂ᵗ))
//! ```
//! (torch's and burn's Adam: ε added to the bias-corrected √v̂.)

use super::{f32s, is_flex, whole_f32};
use burn::backend::{Backend, Flex, TensorMetadata, backend_extension, tensor::FloatTensor};
use burn::optim::{AdamState, AdaptiveMomentumState, LearningRate, ModuleOptimizer, Optimizer};
use burn::prelude::*;
use burn::tensor::DType;

/// The per-tensor step on Flex (other devices: [`FusedAdam`] composes burn's operations).
#[backend_extension(Flex)]
pub trait AdamOps: Backend {
    /// One step: returns (θ, m, v) after it. `step` is lr·√(1 − β₂ᵗ)/(1 − β₁ᵗ) and `eps`
    /// ε·√(1 − β₂ᵗ).
    #[allow(clippy::too_many_arguments)]
    fn adam_step(
        param: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        m: FloatTensor<Self>,
        v: FloatTensor<Self>,
        step: f32,
        beta_1: f32,
        beta_2: f32,
        eps: f32,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);
}

#[allow(clippy::too_many_arguments)]
fn adam_step_composed<B: Backend>(
    param: FloatTensor<B>,
    grad: FloatTensor<B>,
    m: FloatTensor<B>,
    v: FloatTensor<B>,
    step: f32,
    beta_1: f32,
    beta_2: f32,
    eps: f32,
) -> (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>) {
    let m = B::float_add(
        B::float_mul_scalar(m, beta_1.into()),
        B::float_mul_scalar(grad.clone(), (1.0 - beta_1).into()),
    );
    let g2 = B::float_mul(grad.clone(), grad);
    let v = B::float_add(
        B::float_mul_scalar(v, beta_2.into()),
        B::float_mul_scalar(g2, (1.0 - beta_2).into()),
    );
    let denom = B::float_add_scalar(B::float_sqrt(v.clone()), eps.into());
    let delta = B::float_div(B::float_mul_scalar(m.clone(), step.into()), denom);
    (B::float_sub(param, delta), m, v)
}

impl AdamOps for Flex {
    fn adam_step(
        param: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        m: FloatTensor<Self>,
        v: FloatTensor<Self>,
        step: f32,
        beta_1: f32,
        beta_2: f32,
        eps: f32,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        let same = |t: &FloatTensor<Self>| t.dtype() == DType::F32 && t.shape() == param.shape();
        if !(same(&grad) && same(&m) && same(&v) && f32s(&grad).is_some()) {
            return adam_step_composed::<Self>(param, grad, m, v, step, beta_1, beta_2, eps);
        }
        // Copy-on-write: a tensor shared elsewhere (the acting copy of the model) is copied
        // before it is written.
        let (mut param, mut m, mut v) = (whole_f32(param), whole_f32(m), whole_f32(v));
        let g = f32s(&grad).expect("checked above");
        let (p, ms, vs) = (
            param.storage_mut::<f32>(),
            m.storage_mut::<f32>(),
            v.storage_mut::<f32>(),
        );
        adam_loop(p, ms, vs, g, [step, beta_1, beta_2, eps]);
        (param, m, v)
    }
}

avx2_kernel! {
    /// The step over one tensor's values; `k` is (step, β₁, β₂, ε) as in [`AdamOps::adam_step`].
    fn adam_loop(p: &mut [f32], ms: &mut [f32], vs: &mut [f32], g: &[f32], k: [f32; 4]) {
        let [step, beta_1, beta_2, eps] = k;
        let n = g.len();
        let (p, ms, vs) = (&mut p[..n], &mut ms[..n], &mut vs[..n]);
        for i in 0..n {
            let gi = g[i];
            let mi = beta_1 * ms[i] + (1.0 - beta_1) * gi;
            let vi = beta_2 * vs[i] + (1.0 - beta_2) * gi * gi;
            ms[i] = mi;
            vs[i] = vi;
            p[i] -= step * mi / (vi.sqrt() + eps);
        }
    }
}

/// Adam (no weight decay, no AMSGrad) with the fused step; see the module docs.
#[derive(Clone, Debug)]
pub struct FusedAdam {
    pub beta_1: f32,
    pub beta_2: f32,
    pub epsilon: f32,
}

impl FusedAdam {
    /// torch's defaults (β 0.9, 0.999) with `epsilon` (CleanRL: 1e-5), as a module optimizer.
    pub fn init(epsilon: f32) -> ModuleOptimizer {
        ModuleOptimizer::from(FusedAdam {
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon,
        })
    }
}

impl Optimizer for FusedAdam {
    type State<const D: usize> = AdamState<D>;

    fn step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        let (time, m, v) = match state {
            Some(s) => (
                s.momentum.time + 1,
                s.momentum.moment_1,
                s.momentum.moment_2,
            ),
            None => (1, grad.zeros_like(), grad.zeros_like()),
        };
        let t = time as i32;
        let bc2_sqrt = (1.0 - self.beta_2.powi(t)).sqrt();
        let factor = bc2_sqrt / (1.0 - self.beta_1.powi(t));
        let (step, eps) = ((lr * factor as f64) as f32, self.epsilon * bc2_sqrt);
        if !is_flex(&tensor.device()) {
            // Other devices: the same step from burn's operations.
            let m = m.mul_scalar(self.beta_1) + grad.clone().mul_scalar(1.0 - self.beta_1);
            let v = v.mul_scalar(self.beta_2) + grad.square().mul_scalar(1.0 - self.beta_2);
            let p = tensor - m.clone().mul_scalar(step) / v.clone().sqrt().add_scalar(eps);
            let momentum = AdaptiveMomentumState::new(time, m, v);
            return (p, Some(AdamState::new(momentum)));
        }
        let (p, m, v) = <burn::backend::Dispatch as AdamOps>::adam_step(
            tensor.into_dispatch(),
            grad.into_dispatch(),
            m.into_dispatch(),
            v.into_dispatch(),
            step,
            self.beta_1,
            self.beta_2,
            eps,
        );
        let momentum =
            AdaptiveMomentumState::new(time, Tensor::from_dispatch(m), Tensor::from_dispatch(v));
        (Tensor::from_dispatch(p), Some(AdamState::new(momentum)))
    }

    fn to_device<const D: usize>(mut state: Self::State<D>, device: &Device) -> Self::State<D> {
        state.momentum = state.momentum.to_device(device);
        state
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ppo::fused::vals;
    use burn::module::{Module, Param};
    use burn::optim::{AdamConfig, GradientsParams};

    #[derive(Module, Debug)]
    struct Two {
        a: Param<Tensor<2>>,
        b: Param<Tensor<1>>,
    }

    /// Five steps of a loss whose gradient changes every step, against burn's own `Adam`
    /// (same ε, the checkpoint bytes of one read back by the other's fresh optimizer).
    #[test]
    fn fused_adam_follows_burns_adam() {
        let device = Device::flex().autodiff();
        let model = |device: &Device| Two {
            a: Param::from_tensor(Tensor::from_data(
                TensorData::new(vec![0.5f32, -1.0, 2.0, 0.0, 3.0, -0.25], [2, 3]),
                device,
            )),
            b: Param::from_tensor(Tensor::from_data(
                TensorData::new(vec![1.0f32, -2.0], [2]),
                device,
            )),
        };
        let loss = |m: &Two, k: usize| {
            let c = Tensor::<2>::from_data(
                TensorData::new((0..6).map(|i| (i + k) as f32 * 0.3 - 1.0).collect(), [2, 3]),
                &device,
            );
            (m.a.val() * m.a.val() * c).sum() + (m.b.val() * (k as f32 + 1.0)).sum()
        };
        let mut ours = FusedAdam::init(1e-5);
        let mut theirs = AdamConfig::new().with_epsilon(1e-5).init();
        let (mut m1, mut m2) = (model(&device), model(&device));
        for k in 0..5 {
            let g1 = GradientsParams::from_grads(loss(&m1, k).backward(), &m1);
            m1 = ours.step(1e-2, m1, g1);
            let g2 = GradientsParams::from_grads(loss(&m2, k).backward(), &m2);
            m2 = theirs.step(1e-2, m2, g2);
            let (a1, a2) = (vals(m1.a.val()), vals(m2.a.val()));
            let (b1, b2) = (vals(m1.b.val()), vals(m2.b.val()));
            for (x, y) in a1.iter().chain(&b1).zip(a2.iter().chain(&b2)) {
                assert!(
                    (x - y).abs() < 1e-6,
                    "step {k}: {a1:?} {b1:?} vs {a2:?} {b2:?}"
                );
            }
        }
        // The state is burn's AdamState: burn's Adam continues from our bytes.
        let bytes = ours.into_bytes().unwrap();
        let mut resumed = AdamConfig::new()
            .with_epsilon(1e-5)
            .init()
            .from_bytes(bytes)
            .unwrap();
        let g = GradientsParams::from_grads(loss(&m1, 5).backward(), &m1);
        let m3 = resumed.step(1e-2, m1, g);
        let g = GradientsParams::from_grads(loss(&m2, 5).backward(), &m2);
        let m2 = theirs.step(1e-2, m2, g);
        for (x, y) in vals(m3.a.val()).iter().zip(&vals(m2.a.val())) {
            assert!((x - y).abs() < 1e-6);
        }
    }

    /// One step by hand: g = 2, t = 1 → m = 0.2, v = 0.004, step = lr·√0.001/0.1.
    #[test]
    fn first_step_by_hand() {
        let device = Device::flex().autodiff();
        let m = Two {
            a: Param::from_tensor(Tensor::from_data(
                TensorData::new(vec![1.0f32], [1, 1]),
                &device,
            )),
            b: Param::from_tensor(Tensor::from_data(
                TensorData::new(vec![0.0f32], [1]),
                &device,
            )),
        };
        let l = (m.a.val() * 2.0).sum() + m.b.val().sum() * 0.0;
        let g = GradientsParams::from_grads(l.backward(), &m);
        let m = FusedAdam::init(1e-8).step(0.1, m, g);
        // θ − lr·(m/(1−β₁))/(√(v/(1−β₂)) + ε) = 1 − 0.1·2/(2 + 1e-8) ≈ 0.9
        let a = vals(m.a.val())[0];
        assert!((a - 0.9).abs() < 1e-6, "{a}");
    }
}

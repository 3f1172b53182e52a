//! The Gaussian policy's log-density, `log π(a|s) = Σⱼ −½zⱼ² − log σⱼ − ½log 2π` with
//! `z = (a − μ)/σ`, as one burn operation with its own backward pass on Flex (as
//! `ppo::fused::dense`): about ten operations on `[B, A]` tensors and their autodiff nodes become one
//! pass each way. Other backends use the composed form in `model::log_prob_entropy`.

use super::{flex_f32, host_f32};
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::{
    Autodiff, Backend, Flex, TensorMetadata, backend_extension, tensor::FloatTensor,
};
use burn::prelude::*;

/// ½·ln(2π), the Gaussian log-density's constant (one per action dimension).
pub const HALF_LOG_2PI: f32 = 0.918_938_5;

/// The fused log-density (Flex only).
#[backend_extension(Flex, Autodiff)]
pub trait GaussianOps: Backend {
    /// `[B]` log-densities of `actions` `[B, A]` under N(mean `[B, A]`, exp(log_std `[A]`)²).
    fn gaussian_log_prob(
        mean: FloatTensor<Self>,
        log_std: FloatTensor<Self>,
        actions: FloatTensor<Self>,
    ) -> FloatTensor<Self>;

    /// (d/d mean `[B, A]`, d/d log_std `[A]`) of Σᵢ gradᵢ·log πᵢ.
    fn gaussian_log_prob_backward(
        mean: FloatTensor<Self>,
        log_std: FloatTensor<Self>,
        actions: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>);
}

impl GaussianOps for Flex {
    fn gaussian_log_prob(
        mean: FloatTensor<Self>,
        log_std: FloatTensor<Self>,
        actions: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        let a = log_std.shape()[0];
        let (mu, ls, act) = (host_f32(&mean), host_f32(&log_std), host_f32(&actions));
        let inv: Vec<f32> = ls.iter().map(|l| (-l).exp()).collect();
        let base = -ls.iter().sum::<f32>() - a as f32 * HALF_LOG_2PI;
        let lp = mu
            .chunks_exact(a)
            .zip(act.chunks_exact(a))
            .map(|(m, x)| {
                let q: f32 = (0..a).map(|j| ((x[j] - m[j]) * inv[j]).powi(2)).sum();
                base - 0.5 * q
            })
            .collect::<Vec<f32>>();
        let b = lp.len();
        flex_f32(lp, vec![b])
    }

    fn gaussian_log_prob_backward(
        mean: FloatTensor<Self>,
        log_std: FloatTensor<Self>,
        actions: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>) {
        let a = log_std.shape()[0];
        let (mu, ls, act, g) = (
            host_f32(&mean),
            host_f32(&log_std),
            host_f32(&actions),
            host_f32(&grad),
        );
        let inv: Vec<f32> = ls.iter().map(|l| (-l).exp()).collect();
        let mut dmu = vec![0f32; mu.len()];
        let mut dls = vec![0f32; a];
        for (i, gi) in g.iter().enumerate() {
            for j in 0..a {
                let k = i * a + j;
                let z = (act[k] - mu[k]) * inv[j];
                dmu[k] = gi * z * inv[j];
                dls[j] += gi * (z * z - 1.0);
            }
        }
        let shape = mean.shape().to_vec();
        (flex_f32(dmu, shape), flex_f32(dls, vec![a]))
    }
}

impl<B: Backend + GaussianOps, C: CheckpointStrategy> GaussianOps for Autodiff<B, C> {
    fn gaussian_log_prob(
        mean: FloatTensor<Self>,
        log_std: FloatTensor<Self>,
        actions: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct LogProb;

        impl<B: Backend + GaussianOps> Backward<B, 2> for LogProb {
            type State = (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>);

            fn backward(
                self,
                ops: Ops<Self::State, 2>,
                grads: &mut Gradients,
                _checkpointer: &mut Checkpointer,
            ) {
                let (mean, log_std, actions) = ops.state;
                let [node_mean, node_ls] = ops.parents;
                let grad = grads.consume::<B>(&ops.node);
                let (dmu, dls) = B::gaussian_log_prob_backward(mean, log_std, actions, grad);
                if let Some(node) = node_mean {
                    grads.register::<B>(node.id, dmu);
                }
                if let Some(node) = node_ls {
                    grads.register::<B>(node.id, dls);
                }
            }
        }

        let (mu, mu_node) = mean.into_parts();
        let (ls, ls_node) = log_std.into_parts();
        let act = actions.into_primitive();
        match LogProb
            .prepare::<C>([mu_node, ls_node])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let out = B::gaussian_log_prob(mu.clone(), ls.clone(), act.clone());
                prep.finish((mu, ls, act), out)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::gaussian_log_prob(mu, ls, act)),
        }
    }

    fn gaussian_log_prob_backward(
        _mean: FloatTensor<Self>,
        _log_std: FloatTensor<Self>,
        _actions: FloatTensor<Self>,
        _grad: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>) {
        unreachable!("the log-density's backward pass runs on the inner backend")
    }
}

/// log π(actions) `[B]` for a Gaussian head (Flex devices; see `model::log_prob_entropy`).
pub fn gaussian_log_prob(mean: Tensor<2>, log_std: Tensor<1>, actions: Tensor<2>) -> Tensor<1> {
    Tensor::from_dispatch(<burn::backend::Dispatch as GaussianOps>::gaussian_log_prob(
        mean.into_dispatch(),
        log_std.into_dispatch(),
        actions.into_dispatch(),
    ))
}

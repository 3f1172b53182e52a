//! The gradient visitors: the global norm (in place on Flex), scaling, adding pieces' gradients
//! in order, and making parameters leaves again.

use super::*;

/// Σ g² over every parameter's gradient. On a device kept in host memory (Flex, `host`) each
/// gradient's values are read and summed in f64 as they are: one pass, no tensor operations
/// (three per parameter, 36 on CartPole's actor-critic, were a tenth of a small minibatch's
/// fixed cost). Elsewhere (`--device ndarray`, a GPU) the sum stays on the device until one
/// read at the end.
pub(super) struct GradSquares<'a> {
    pub(super) grads: &'a GradientsParams,
    pub(super) host: bool,
    pub(super) total: f64,
    pub(super) sum: Option<Tensor<1>>,
}

impl GradSquares<'_> {
    /// √Σ g².
    pub(super) fn norm(self) -> f64 {
        let device = self.sum.map_or(0.0, |s| s.into_scalar::<f32>() as f64);
        (self.total + device).sqrt()
    }
}

impl ModuleVisitor for GradSquares<'_> {
    fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(p.id) {
            if self.host {
                let sq = sum_of_squares;
                // Natively, read in place where it is a Flex f32 tensor (a copy of each
                // gradient was ≈ 2 % of a CartPole run); else (and in the browser build,
                // whose size budget has no room for it) through a copy of its data.
                #[cfg(not(target_arch = "wasm32"))]
                let g = {
                    let t = g.into_dispatch();
                    if let burn::backend::DispatchTensorKind::Flex(
                        burn::backend::BackendTensor::Float(f),
                    ) = &t.kind
                        && let Some(v) = crate::ppo::fused::f32s(f)
                    {
                        self.total += sq(v);
                        return;
                    }
                    Tensor::<D>::from_dispatch(t)
                };
                let data = g.into_data();
                self.total += match data.as_slice::<f32>() {
                    Ok(v) => sq(v),
                    Err(_) => sq(&data
                        .convert::<f32>()
                        .try_to_vec::<f32>()
                        .expect("f32 values")),
                };
                return;
            }
            let s = g.powi_scalar(2).sum();
            self.sum = Some(match self.sum.take() {
                Some(acc) => acc + s,
                None => s,
            });
        }
    }
}

/// Σ x² in f64 over eight interleaved partial sums (lane j takes every eighth value from j,
/// then the lanes are added in order), so that it vectorizes: one running sum was a chain of
/// dependent additions, ≈ 2 % of a CartPole run.
pub(super) fn sum_of_squares(v: &[f32]) -> f64 {
    let mut acc = [0.0f64; 8];
    let chunks = v.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for (a, &x) in acc.iter_mut().zip(c) {
            *a += (x as f64) * (x as f64);
        }
    }
    for (a, &x) in acc.iter_mut().zip(rest) {
        *a += (x as f64) * (x as f64);
    }
    acc.iter().sum()
}

pub(super) struct ScaleGrads<'a> {
    pub(super) grads: &'a mut GradientsParams,
    pub(super) scale: f32,
}

impl ModuleVisitor for ScaleGrads<'_> {
    fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.remove::<D>(p.id) {
            self.grads.register(p.id, g.mul_scalar(self.scale));
        }
    }
}

/// Adds `from`'s gradients to `into`'s, parameter by parameter.
#[cfg(not(target_arch = "wasm32"))]
pub(super) struct AddGrads<'a> {
    pub(super) into: &'a mut GradientsParams,
    pub(super) from: &'a mut GradientsParams,
}

#[cfg(not(target_arch = "wasm32"))]
impl ModuleVisitor for AddGrads<'_> {
    fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
        if let Some(g) = self.from.remove::<D>(p.id) {
            let sum = match self.into.remove::<D>(p.id) {
                Some(acc) => acc + g,
                None => g,
            };
            self.into.register(p.id, sum);
        }
    }
}

/// Each parameter as a new leaf of the autodiff graph (same id and values, no copy), so that
/// a forward pass through this copy builds a graph of its own.
#[cfg(not(target_arch = "wasm32"))]
pub(super) struct Releaf;

#[cfg(not(target_arch = "wasm32"))]
impl burn::module::ModuleMapper for Releaf {
    fn map_float<const D: usize>(&mut self, p: Param<Tensor<D>>) -> Param<Tensor<D>> {
        p.map(|t| t.detach().require_grad())
    }
}

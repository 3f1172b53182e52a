//! The networks an agent trains, the MLP or the gridnet, behind one enum, with the two
//! macros that dispatch over it.

use super::*;

/// The network an agent trains: the MLP actor-critic, or the gridnet of a masked grid policy.
/// (Two of them live in an agent, so the size difference is no concern.)
#[derive(Clone, Debug)]
#[allow(clippy::large_enum_variant)]
pub(super) enum Net {
    Mlp(ActorCritic),
    #[cfg(not(target_arch = "wasm32"))]
    Grid(Gridnet),
}

/// `body` with `m` bound to the network inside `net`, whichever it is.
macro_rules! each_net {
    ($net:expr, $m:ident => $body:expr) => {
        match $net {
            Net::Mlp($m) => $body,
            #[cfg(not(target_arch = "wasm32"))]
            Net::Grid($m) => $body,
        }
    };
}

/// `Net` of the same kind holding `body`'s network (`m` bound to the one inside `net`).
macro_rules! map_net {
    ($net:expr, $m:ident => $body:expr) => {
        match $net {
            Net::Mlp($m) => Net::Mlp($body),
            #[cfg(not(target_arch = "wasm32"))]
            Net::Grid($m) => Net::Grid($body),
        }
    };
}

impl Net {
    pub(super) fn policy(&self) -> &dyn Policy {
        each_net!(self, m => m as &dyn Policy)
    }

    pub(super) fn valid(&self) -> Net {
        map_net!(self, m => m.valid())
    }

    /// The host copy for acting, where it applies.
    #[cfg(not(target_arch = "wasm32"))]
    pub(super) fn host(&self, kind: ActionKind, device: &Device) -> Option<HostMlp> {
        match self {
            Net::Mlp(m) => HostMlp::new(m, kind, device),
            _ => None,
        }
    }

    pub(super) fn visit<V: ModuleVisitor>(&self, v: &mut V) {
        each_net!(self, m => m.visit(v))
    }

    pub(super) fn grads(&self, loss: Tensor<1>) -> GradientsParams {
        each_net!(self, m => GradientsParams::from_grads(loss.backward(), m))
    }

    /// A copy whose parameters are new autodiff leaves ([`Releaf`]).
    #[cfg(not(target_arch = "wasm32"))]
    pub(super) fn releafed(&self) -> Net {
        map_net!(self, m => m.clone().map(&mut Releaf))
    }

    pub(super) fn step(
        self,
        optim: &mut burn::optim::ModuleOptimizer,
        lr: f64,
        g: GradientsParams,
    ) -> Net {
        map_net!(self, m => optim.step(lr, m, g))
    }

    pub(super) fn to_bytes(&self) -> Result<Vec<u8>, String> {
        let b = each_net!(self, m => m.clone().into_record().into_bytes());
        b.map(|b| b.to_vec()).map_err(|e| e.to_string())
    }

    pub(super) fn load(&self, rec: burn::store::ModuleRecord) -> Result<Net, String> {
        let e = |e: burn::store::RecordError| format!("model weights: {e}");
        Ok(map_net!(self, m => m.clone().try_load_record(rec).map_err(e)?))
    }
}

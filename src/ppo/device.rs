//! Which burn device runs the networks (`--device`).

use burn::prelude::*;

/// Which burn device runs the networks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
#[cfg_attr(not(target_arch = "wasm32"), derive(clap::ValueEnum))]
pub enum DeviceKind {
    /// burn's pure-Rust CPU backend (the successor of burn-ndarray).
    #[default]
    Flex,
    /// The deprecated burn-ndarray backend (cargo feature `ndarray`).
    Ndarray,
    /// burn's wgpu backend (cargo feature `wgpu`, native): the default GPU through Vulkan, Metal
    /// or DX12 (`CUBECL_WGPU_DEFAULT_DEVICE` picks another, e.g. `Cpu` for Mesa's lavapipe).
    /// pgae's fused MLP operations are Flex-only: here the model runs on burn's composed ops.
    Wgpu,
}

impl DeviceKind {
    pub fn device(&self) -> Result<Device, String> {
        match self {
            DeviceKind::Flex => Ok(Device::flex()),
            // Deprecated by burn in favour of flex; offered because users name it.
            #[cfg(feature = "ndarray")]
            #[allow(deprecated)]
            DeviceKind::Ndarray => Ok(Device::ndarray()),
            #[cfg(not(feature = "ndarray"))]
            DeviceKind::Ndarray => {
                Err("this build has no ndarray backend; rebuild with `--features ndarray`".into())
            }
            #[cfg(all(feature = "wgpu", not(target_arch = "wasm32")))]
            DeviceKind::Wgpu => Ok(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
            #[cfg(not(all(feature = "wgpu", not(target_arch = "wasm32"))))]
            DeviceKind::Wgpu => Err(
                "this build has no wgpu backend; rebuild natively with `--features wgpu`".into(),
            ),
        }
    }
}

//! microRTS' observation and action spaces as numbers: one definition each, compiled in every
//! build (the gridnet and its fused kernels in `ppo` read them without the `microrts`
//! feature; `env::microrts` re-exports them).

/// One-hot planes of a cell: hit points, resources, owner, unit type (+1, 0 = empty), action.
pub const PLANES: [usize; 5] = [5, 5, 3, 8, 6];
/// Channels of an observation cell (the sum of [`PLANES`]).
pub const OBS_CHANNELS: usize = sum(&PLANES);
/// The components of a cell's action: type, move, harvest, return, produce direction, produce
/// type, attack cell (7 × 7 around the unit).
pub const ACTION_COMPONENTS: [usize; 7] = [6, 4, 4, 4, 4, 7, 49];
/// Mask entries per cell, which are also the gridnet's logits per cell (the sum of
/// [`ACTION_COMPONENTS`]).
pub const MASK_DIM: usize = sum(&ACTION_COMPONENTS);

const fn sum(x: &[usize]) -> usize {
    let (mut s, mut i) = (0, 0);
    while i < x.len() {
        s += x[i];
        i += 1;
    }
    s
}

#[cfg(test)]
mod tests {
    /// gym-microrts' numbers (`MicroRTSGridModeVecEnv`: 27 observation planes, 78 action
    /// logits per cell in 7 components).
    #[test]
    fn the_spaces_are_gym_microrts_numbers() {
        assert_eq!((super::OBS_CHANNELS, super::MASK_DIM), (27, 78));
        assert_eq!(super::ACTION_COMPONENTS.len(), 7);
    }
}

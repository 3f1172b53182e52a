//! NumPy's default random generator, bit for bit: `SeedSequence` → `PCG64` → `random()` and
//! `uniform()`, which is what Gymnasium's `env.np_random` is after `reset(seed=s)`. With it a
//! pure-Rust env seeded with `s` starts from exactly the state Gymnasium starts from.

use serde::{Deserialize, Serialize};

const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
const XSHIFT: u32 = 16;
const POOL_SIZE: usize = 4;

/// `np.random.SeedSequence(seed).generate_state(n_words, np.uint32)` for a non-negative
/// integer seed with no spawn key.
pub fn seed_sequence_state(seed: u64, n_words: usize) -> Vec<u32> {
    // The entropy as little-endian 32-bit words (0 is one word).
    let mut entropy = vec![seed as u32];
    if seed >> 32 != 0 {
        entropy.push((seed >> 32) as u32);
    }
    let mut hash_const = INIT_A;
    let hashmix = |value: u32, hc: &mut u32| -> u32 {
        let mut v = value ^ *hc;
        *hc = hc.wrapping_mul(MULT_A);
        v = v.wrapping_mul(*hc);
        v ^ (v >> XSHIFT)
    };
    let mix = |x: u32, y: u32| -> u32 {
        let r = MIX_MULT_L
            .wrapping_mul(x)
            .wrapping_sub(MIX_MULT_R.wrapping_mul(y));
        r ^ (r >> XSHIFT)
    };
    let mut pool = [0u32; POOL_SIZE];
    for (i, p) in pool.iter_mut().enumerate() {
        let e = entropy.get(i).copied().unwrap_or(0);
        *p = hashmix(e, &mut hash_const);
    }
    for i_src in 0..POOL_SIZE {
        for i_dst in 0..POOL_SIZE {
            if i_src != i_dst {
                let h = hashmix(pool[i_src], &mut hash_const);
                pool[i_dst] = mix(pool[i_dst], h);
            }
        }
    }
    for &e in entropy.iter().skip(POOL_SIZE) {
        for p in pool.iter_mut() {
            let h = hashmix(e, &mut hash_const);
            *p = mix(*p, h);
        }
    }
    let mut hash_const = INIT_B;
    (0..n_words)
        .map(|i| {
            let mut v = pool[i % POOL_SIZE] ^ hash_const;
            hash_const = hash_const.wrapping_mul(MULT_B);
            v = v.wrapping_mul(hash_const);
            v ^ (v >> XSHIFT)
        })
        .collect()
}

const PCG_MULT: u128 = 0x2360_ED05_1FC6_5DA4_4385_DF64_9FCC_F645;

/// NumPy's `PCG64` bit generator (XSL-RR 128/64).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Pcg64 {
    state: u128,
    inc: u128,
}

impl Pcg64 {
    /// `np.random.PCG64(np.random.SeedSequence(seed))`.
    pub fn from_seed(seed: u64) -> Self {
        let w = seed_sequence_state(seed, 8);
        let word = |k: usize| (w[2 * k] as u64) | ((w[2 * k + 1] as u64) << 32);
        let initstate = ((word(0) as u128) << 64) | word(1) as u128;
        let initseq = ((word(2) as u128) << 64) | word(3) as u128;
        let mut rng = Pcg64 {
            state: 0,
            inc: (initseq << 1) | 1,
        };
        rng.step();
        rng.state = rng.state.wrapping_add(initstate);
        rng.step();
        rng
    }

    fn step(&mut self) {
        self.state = self.state.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
    }

    pub fn next_u64(&mut self) -> u64 {
        self.step();
        let s = self.state;
        let rot = (s >> 122) as u32;
        (((s >> 64) as u64) ^ (s as u64)).rotate_right(rot)
    }

    /// `Generator.random()`: a double in [0, 1) with 53 random bits.
    pub fn random(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// `Generator.uniform(low, high)`.
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.random()
    }

    /// `Generator.standard_normal()`: NumPy's 256-layer ziggurat over the same raw stream,
    /// with NumPy's own tables, so the draws are bit-identical.
    pub fn standard_normal(&mut self) -> f64 {
        use super::ziggurat_tables::{FI, KI, WI, ZIGGURAT_NOR_INV_R, ZIGGURAT_NOR_R};
        loop {
            let mut r = self.next_u64();
            let idx = (r & 0xff) as usize;
            r >>= 8;
            let sign = r & 1;
            let rabs = (r >> 1) & 0x000f_ffff_ffff_ffff;
            let mut x = rabs as f64 * WI[idx];
            if sign == 1 {
                x = -x;
            }
            if rabs < KI[idx] {
                return x; // 99.3% of draws
            }
            if idx == 0 {
                // The tail beyond r (1 − U avoids log(0), as NumPy does).
                loop {
                    let xx = -ZIGGURAT_NOR_INV_R * (-self.random()).ln_1p();
                    let yy = -(-self.random()).ln_1p();
                    if yy + yy > xx * xx {
                        return if (rabs >> 8) & 1 == 1 {
                            -(ZIGGURAT_NOR_R + xx)
                        } else {
                            ZIGGURAT_NOR_R + xx
                        };
                    }
                }
            } else if (FI[idx - 1] - FI[idx]) * self.random() + FI[idx] < (-0.5 * x * x).exp() {
                return x;
            }
        }
    }

    /// The raw state, for checkpoints.
    pub fn to_words(&self) -> [u64; 4] {
        [
            (self.state >> 64) as u64,
            self.state as u64,
            (self.inc >> 64) as u64,
            self.inc as u64,
        ]
    }

    pub fn from_words(w: [u64; 4]) -> Self {
        Pcg64 {
            state: ((w[0] as u128) << 64) | w[1] as u128,
            inc: ((w[2] as u128) << 64) | w[3] as u128,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Reference values printed by NumPy 2 (`np.random.SeedSequence(s).generate_state(4)` and
    // `np.random.default_rng(s).random(3)`); see tests/golden/gen.py, which records them too.
    #[test]
    fn matches_numpy_default_rng() {
        let mut r = Pcg64::from_seed(0);
        let got: Vec<f64> = (0..3).map(|_| r.random()).collect();
        assert_eq!(
            got,
            [0.6369616873214543, 0.2697867137638703, 0.04097352393619469]
        );
        let mut r = Pcg64::from_seed(42);
        let got: Vec<f64> = (0..3).map(|_| r.random()).collect();
        assert_eq!(
            got,
            [0.7739560485559633, 0.4388784397520523, 0.8585979199113825]
        );
        // A seed wider than 32 bits is two entropy words.
        let mut r = Pcg64::from_seed((1 << 40) + 5);
        let got: Vec<f64> = (0..3).map(|_| r.random()).collect();
        assert_eq!(
            got,
            [0.004739459374490829, 0.3725845824112115, 0.5872294266977701]
        );
        assert_eq!(
            seed_sequence_state(42, 4),
            [3444837047, 2669555309, 2046530742, 3581440988]
        );
    }
}

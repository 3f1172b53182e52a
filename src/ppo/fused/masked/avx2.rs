//! The head 8 lanes wide with AVX2 intrinsics: the same padded layout, masks, exp and order
//! of operations per lane as the portable code in mod.rs, each component's groups in vector
//! registers from load to store (the portable code's selects and small loops do not all
//! vectorize). Reductions within a group go by a fixed tree, so a run's numbers are the same
//! at any thread count; they differ from the portable code's in the last bits.

use super::{ACTION_COMPONENTS, LANES, MASK_DIM, MASKED, PADDED, PADDED_AT};
use std::arch::x86_64::*;

/// Groups of 8 in a padded cell.
const GROUPS: usize = PADDED / LANES;

/// Per group: where its values start among the cell's 78 and how many of its lanes are
/// values (the rest padding).
const GROUP_SRC: [(usize, usize); GROUPS] = {
    let mut out = [(0, 0); GROUPS];
    let (mut k, mut off) = (0, 0);
    while k < 7 {
        let (at, span) = PADDED_AT[k];
        let mut g = 0;
        while g < span / LANES {
            let left = ACTION_COMPONENTS[k] - g * LANES;
            out[at / LANES + g] = (off + g * LANES, if left < LANES { left } else { LANES });
            g += 1;
        }
        off += ACTION_COMPONENTS[k];
        k += 1;
    }
    out
};

/// Lane masks for a group's first 0..=8 lanes.
const FIRST: [[i32; LANES]; LANES + 1] = {
    let mut out = [[0; LANES]; LANES + 1];
    let mut n = 0;
    while n <= LANES {
        let mut i = 0;
        while i < n {
            out[n][i] = -1;
            i += 1;
        }
        n += 1;
    }
    out
};

#[inline]
#[target_feature(enable = "avx2")]
fn first(n: usize) -> __m256i {
    // SAFETY: FIRST[n] is 8 i32s; loadu has no alignment requirement.
    unsafe { _mm256_loadu_si256(FIRST[n].as_ptr().cast()) }
}

#[inline]
#[target_feature(enable = "avx2")]
fn hmax(v: __m256) -> f32 {
    let m = _mm_max_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
    let m = _mm_max_ps(m, _mm_movehl_ps(m, m));
    _mm_cvtss_f32(_mm_max_ss(m, _mm_shuffle_ps::<1>(m, m)))
}

#[inline]
#[target_feature(enable = "avx2")]
fn hsum(v: __m256) -> f32 {
    let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
    let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    _mm_cvtss_f32(_mm_add_ss(s, _mm_shuffle_ps::<1>(s, s)))
}

/// `super::exp_nonpositive`, 8 lanes.
#[inline]
#[target_feature(enable = "avx2")]
fn exp_nonpositive(x: __m256) -> __m256 {
    let set = _mm256_set1_ps;
    let low = set(-87.0);
    let t = _mm256_max_ps(x, low);
    let y = _mm256_add_ps(
        _mm256_mul_ps(t, set(std::f32::consts::LOG2_E)),
        set(12_582_912.0),
    );
    let kf = _mm256_sub_ps(y, set(12_582_912.0));
    let bits = _mm256_add_epi32(
        _mm256_sub_epi32(_mm256_castps_si256(y), _mm256_set1_epi32(0x4B40_0000)),
        _mm256_set1_epi32(127),
    );
    let scale = _mm256_castsi256_ps(_mm256_slli_epi32::<23>(bits));
    let r = _mm256_sub_ps(
        _mm256_sub_ps(t, _mm256_mul_ps(kf, set(0.693_145_75))),
        _mm256_mul_ps(kf, set(1.428_606_8e-6)),
    );
    let mut p = set(1.0 / 5040.0);
    for c in [
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ] {
        p = _mm256_add_ps(_mm256_mul_ps(p, r), set(c));
    }
    let e = _mm256_mul_ps(p, scale);
    _mm256_and_ps(e, _mm256_cmp_ps::<_CMP_GE_OQ>(x, low))
}

/// One cell's softmaxes in registers: per group the valid lanes (all-ones bits), the
/// log-softmax and the probabilities; `None` when nothing in the cell is valid.
struct Soft {
    valid: [__m256; GROUPS],
    lp: [__m256; GROUPS],
    p: [__m256; GROUPS],
}

/// # Safety
/// `l` and `m` point at a cell's 78 logits and mask values.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn softmax(l: *const f32, m: *const f32) -> Option<Soft> {
    let zero = _mm256_setzero_ps();
    let (mut valid, mut any) = ([zero; GROUPS], zero);
    for g in 0..GROUPS {
        let (src, n) = GROUP_SRC[g];
        // SAFETY: lanes beyond the group's n values are not read (masked load).
        let mv = unsafe { _mm256_maskload_ps(m.add(src), first(n)) };
        valid[g] = _mm256_cmp_ps::<_CMP_GT_OQ>(mv, _mm256_set1_ps(0.5));
        any = _mm256_or_ps(any, valid[g]);
    }
    if _mm256_movemask_ps(any) == 0 {
        return None;
    }
    let mut x = [zero; GROUPS];
    for g in 0..GROUPS {
        let (src, n) = GROUP_SRC[g];
        let lanes = first(n);
        // SAFETY: as above.
        let lv = unsafe { _mm256_maskload_ps(l.add(src), lanes) };
        // Masked: −1e8; padding: −∞ (no part of any max, sum or softmax).
        let base = _mm256_blendv_ps(
            _mm256_set1_ps(f32::NEG_INFINITY),
            _mm256_set1_ps(MASKED),
            _mm256_castsi256_ps(lanes),
        );
        x[g] = _mm256_blendv_ps(base, lv, valid[g]);
    }
    // Per component its max, broadcast to each of its groups; then every group's exp at
    // once (independent chains), then per component its sum.
    let mut max = [zero; GROUPS];
    for (at, span) in PADDED_AT {
        let gs = at / LANES..(at + span) / LANES;
        let mut mx = x[gs.start];
        for g in gs.clone() {
            mx = _mm256_max_ps(mx, x[g]);
        }
        let mx = _mm256_set1_ps(hmax(mx));
        for g in gs {
            max[g] = mx;
        }
    }
    let (mut lp, mut p) = ([zero; GROUPS], [zero; GROUPS]);
    for g in 0..GROUPS {
        lp[g] = _mm256_sub_ps(x[g], max[g]);
        p[g] = exp_nonpositive(lp[g]);
    }
    let mut z = [0f32; 8];
    for (k, (at, span)) in PADDED_AT.into_iter().enumerate() {
        let gs = at / LANES..(at + span) / LANES;
        let mut zs = p[gs.start];
        for g in gs.start + 1..gs.end {
            zs = _mm256_add_ps(zs, p[g]);
        }
        z[k] = hsum(zs);
    }
    let (mut log_z, mut inv_z) = ([zero; GROUPS], [zero; GROUPS]);
    for (k, (at, span)) in PADDED_AT.into_iter().enumerate() {
        let (lz, iz) = (_mm256_set1_ps(z[k].ln()), _mm256_set1_ps(1.0 / z[k]));
        for g in at / LANES..(at + span) / LANES {
            (log_z[g], inv_z[g]) = (lz, iz);
        }
    }
    for g in 0..GROUPS {
        lp[g] = _mm256_sub_ps(lp[g], log_z[g]);
        p[g] = _mm256_mul_ps(p[g], inv_z[g]);
    }
    Some(Soft { valid, lp, p })
}

/// `super::head_row` with AVX2.
#[target_feature(enable = "avx2")]
pub(super) fn head_row(l: &[f32], m: &[f32], a: &[f32]) -> (f32, f32) {
    let cells = l.len() / MASK_DIM;
    assert!(
        m.len() == cells * MASK_DIM && a.len() == cells * 7,
        "head: shapes"
    );
    let uniform = super::uniform_cell_log_prob();
    let (mut logp, mut ent) = (0f32, _mm256_setzero_ps());
    let mut lp = [0f32; PADDED];
    for cell in 0..cells {
        // SAFETY: the cell's 78 values are inside `l` and `m` (asserted above).
        let soft = unsafe {
            softmax(
                l.as_ptr().add(cell * MASK_DIM),
                m.as_ptr().add(cell * MASK_DIM),
            )
        };
        let Some(s) = soft else {
            logp += uniform; // nothing valid: every component uniform, no entropy
            continue;
        };
        for g in 0..GROUPS {
            // −Σ p log p over the valid lanes (the others' bits are cleared).
            let plp = _mm256_and_ps(s.valid[g], _mm256_mul_ps(s.p[g], s.lp[g]));
            ent = _mm256_sub_ps(ent, plp);
            // SAFETY: group g's 8 floats are inside `lp`.
            unsafe { _mm256_storeu_ps(lp.as_mut_ptr().add(g * LANES), s.lp[g]) };
        }
        let ac = &a[cell * 7..][..7];
        for (k, (at, _)) in PADDED_AT.into_iter().enumerate() {
            let chosen = ac[k] as usize;
            debug_assert!(
                chosen < ACTION_COMPONENTS[k],
                "action {chosen} of component {k}"
            );
            logp += lp[at + chosen];
        }
    }
    (logp, hsum(ent))
}

/// `super::head_row_backward` with AVX2.
#[target_feature(enable = "avx2")]
pub(super) fn head_row_backward(
    l: &[f32],
    m: &[f32],
    a: &[f32],
    g_lp: f32,
    g_ent: f32,
    dl: &mut [f32],
) {
    let cells = l.len() / MASK_DIM;
    assert!(
        m.len() == cells * MASK_DIM && a.len() == cells * 7 && dl.len() == cells * MASK_DIM,
        "head backward: shapes"
    );
    let (glp, gent, one) = (
        _mm256_set1_ps(g_lp),
        _mm256_set1_ps(g_ent),
        _mm256_set1_ps(1.0),
    );
    let mut d = [0f32; PADDED];
    for cell in 0..cells {
        // SAFETY: the cell's 78 values are inside `l` and `m` (asserted above).
        let soft = unsafe {
            softmax(
                l.as_ptr().add(cell * MASK_DIM),
                m.as_ptr().add(cell * MASK_DIM),
            )
        };
        let Some(s) = soft else {
            continue; // no gradient: every component's softmax is uniform over −1e8 logits
        };
        let (ac, mc) = (&a[cell * 7..][..7], &m[cell * MASK_DIM..][..MASK_DIM]);
        let mut off = 0;
        for (k, (at, span)) in PADDED_AT.into_iter().enumerate() {
            let gs = at / LANES..(at + span) / LANES;
            // dH/dl_j = −p_j (log p_j + 1 − S) with S = Σ_valid p (log p + 1);
            // d log p_a/dl_j = [j = a] − p_j (valid j only).
            let mut qs = _mm256_setzero_ps();
            for g in gs.clone() {
                let q = _mm256_mul_ps(s.p[g], _mm256_add_ps(s.lp[g], one));
                qs = _mm256_add_ps(qs, _mm256_and_ps(s.valid[g], q));
            }
            let sum = _mm256_set1_ps(hsum(qs));
            for g in gs {
                let h = _mm256_sub_ps(_mm256_add_ps(s.lp[g], one), sum);
                let dg = _mm256_sub_ps(
                    _mm256_mul_ps(_mm256_sub_ps(_mm256_setzero_ps(), glp), s.p[g]),
                    _mm256_mul_ps(gent, _mm256_mul_ps(s.p[g], h)),
                );
                // SAFETY: group g's 8 floats are inside `d`.
                unsafe {
                    _mm256_storeu_ps(d.as_mut_ptr().add(g * LANES), _mm256_and_ps(s.valid[g], dg))
                };
            }
            let chosen = ac[k] as usize;
            if mc[off + chosen] > 0.5 {
                d[at + chosen] += g_lp;
            }
            off += ACTION_COMPONENTS[k];
        }
        let dc = &mut dl[cell * MASK_DIM..][..MASK_DIM];
        for g in 0..GROUPS {
            let (src, n) = GROUP_SRC[g];
            // SAFETY: only the group's n values are written (masked store), inside `dc`.
            unsafe {
                let v = _mm256_loadu_ps(d.as_ptr().add(g * LANES));
                _mm256_maskstore_ps(dc.as_mut_ptr().add(src), first(n), v);
            }
        }
    }
}

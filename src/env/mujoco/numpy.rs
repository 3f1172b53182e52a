//! NumPy's summation order, for bit-identical rewards.

use std::ops::Add;

/// `np.sum` of a contiguous array: NumPy's pairwise summation (`pairwise_sum` in
/// `loops_utils.h`): fewer than 8 values are added in order starting from −0.0; up to 128 go
/// through 8 interleaved accumulators combined as ((r0+r1)+(r2+r3))+((r4+r5)+(r6+r7)), the
/// remainder added in order; longer arrays split in halves at a multiple of 8. The
/// accumulator type is the element type (float32 sums stay float32).
pub fn pairwise_sum<T: Copy + Add<Output = T> + NegZero>(a: &[T]) -> T {
    let n = a.len();
    if n < 8 {
        let mut res = T::NEG_ZERO;
        for x in a {
            res = res + *x;
        }
        res
    } else if n <= 128 {
        let mut r = [a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]];
        let full = n - n % 8;
        let mut i = 8;
        while i < full {
            for j in 0..8 {
                r[j] = r[j] + a[i + j];
            }
            i += 8;
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for x in &a[full..] {
            res = res + *x;
        }
        res
    } else {
        let mut n2 = n / 2;
        n2 -= n2 % 8;
        pairwise_sum(&a[..n2]) + pairwise_sum(&a[n2..])
    }
}

/// The `-0.0` NumPy starts short sums from.
pub trait NegZero {
    const NEG_ZERO: Self;
}

impl NegZero for f32 {
    const NEG_ZERO: f32 = -0.0;
}

impl NegZero for f64 {
    const NEG_ZERO: f64 = -0.0;
}

#[cfg(test)]
mod tests {
    use super::pairwise_sum;

    #[test]
    fn pairwise_order_differs_from_sequential_as_numpy_does() {
        // Sixteen f32 values: the accumulators pair a[j] with a[j + 8], so 1e8 and −1e8
        // cancel before any 1 meets them; in order, seven ones vanish against 1e8.
        let mut v = vec![1.0f32; 16];
        v[0] = 1e8;
        v[8] = -1e8;
        assert_eq!(pairwise_sum(&v), 14.0);
        let sequential: f32 = v.iter().sum();
        assert_ne!(sequential, 14.0);
        assert_eq!(pairwise_sum::<f64>(&[]), 0.0);
        assert!(pairwise_sum::<f64>(&[]).is_sign_negative());
        let long: Vec<f64> = (0..300).map(|i| i as f64).collect();
        assert_eq!(pairwise_sum(&long), 299.0 * 300.0 / 2.0);
    }
}

//! Lane-wise reductions shared by the HMM pass ([`crate::hmm`]) and the detection rules
//! ([`crate::rules`]): kept apart so that neither module imports the other for them.

/// SIMD-friendly lane count of the reductions.
pub(crate) const LANES: usize = 8;

/// Maximum of a slice (lane-wise, vectorises); `-inf` if empty.
#[inline(always)]
pub fn row_max(x: &[f32]) -> f32 {
    let mut lanes = [f32::NEG_INFINITY; LANES];
    let chunks = x.chunks_exact(LANES);
    let rest = chunks.remainder();
    for ch in chunks {
        for (l, &v) in lanes.iter_mut().zip(ch) {
            *l = if v > *l { v } else { *l };
        }
    }
    lanes
        .iter()
        .chain(rest)
        .copied()
        .fold(f32::NEG_INFINITY, |m, v| if v > m { v } else { m })
}

/// Maximum of `x` over the entries with `m > 0` (lane-wise, vectorises); `-inf` if there is none.
#[inline(always)]
pub fn row_max_masked(x: &[f32], m: &[f32]) -> f32 {
    let mut lanes = [f32::NEG_INFINITY; LANES];
    let n = x.len().min(m.len());
    let (x, m) = (&x[..n], &m[..n]);
    let xc = x.chunks_exact(LANES);
    let mc = m.chunks_exact(LANES);
    let (xr, mr) = (xc.remainder(), mc.remainder());
    for (ch, mch) in xc.zip(mc) {
        for ((l, &v), &mv) in lanes.iter_mut().zip(ch).zip(mch) {
            let v = if mv > 0.0 { v } else { f32::NEG_INFINITY };
            *l = if v > *l { v } else { *l };
        }
    }
    let mut best = lanes
        .iter()
        .copied()
        .fold(f32::NEG_INFINITY, |a, v| if v > a { v } else { a });
    for (&v, &mv) in xr.iter().zip(mr) {
        if mv > 0.0 && v > best {
            best = v;
        }
    }
    best
}

/// First index `c` with `m[c] > 0` and `x[c] == v` (0 if none).
#[inline(always)]
pub fn first_masked(x: &[f32], m: &[f32], v: f32) -> usize {
    x.iter()
        .zip(m)
        .position(|(&xv, &mv)| mv > 0.0 && xv == v)
        .unwrap_or(0)
}

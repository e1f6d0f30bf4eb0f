//! Lane-wise reductions shared by the HMM pass ([`crate::hmm`]) and the detection rules
//! ([`crate::rules`]): kept apart so that neither module imports the other for them.

/// SIMD-friendly lane count of the reductions.
pub(crate) const LANES: usize = 8;

/// Lanes of one accumulator of the wide maxima (a 512-bit register); four independent ones, so the
/// chain of dependent `max` operations does not serialise the loop (the 8-lane form is one chain).
const WL: usize = 16;

/// Four accumulators over chunks of `4·WL`, reduced to one value (order-free for non-zero maxima).
#[inline(always)]
fn wide_max_chunks<'a>(chunks: impl Iterator<Item = (&'a [f32], Option<&'a [f32]>)>) -> f32 {
    #[inline(always)]
    fn upd(l: &mut [f32; WL], x: &[f32], m: Option<&[f32]>) {
        match m {
            None => {
                for (l, &v) in l.iter_mut().zip(&x[..WL]) {
                    *l = if v > *l { v } else { *l };
                }
            }
            Some(m) => {
                for ((l, &v), &mv) in l.iter_mut().zip(&x[..WL]).zip(&m[..WL]) {
                    let v = if mv > 0.0 { v } else { f32::NEG_INFINITY };
                    *l = if v > *l { v } else { *l };
                }
            }
        }
    }
    let mut a = [[f32::NEG_INFINITY; WL]; 4];
    let [a0, a1, a2, a3] = &mut a;
    for (ch, m) in chunks {
        let part = |k: usize| m.map(|m| &m[k * WL..(k + 1) * WL]);
        upd(a0, &ch[..WL], part(0));
        upd(a1, &ch[WL..2 * WL], part(1));
        upd(a2, &ch[2 * WL..3 * WL], part(2));
        upd(a3, &ch[3 * WL..4 * WL], part(3));
    }
    for i in 0..WL {
        let x = if a1[i] > a0[i] { a1[i] } else { a0[i] };
        let y = if a3[i] > a2[i] { a3[i] } else { a2[i] };
        a0[i] = if y > x { y } else { x };
    }
    let mut n = WL / 2;
    while n > 0 {
        for i in 0..n {
            a0[i] = if a0[i + n] > a0[i] { a0[i + n] } else { a0[i] };
        }
        n /= 2;
    }
    a0[0]
}

/// Maximum of a slice (vectorises); `-inf` if empty; NaNs are skipped.
///
/// The same value, bit for bit, as [`row_max_lanes8`] (the first form, kept as the reference): the
/// maximum of the non-NaN entries does not depend on the order they are compared in, except for the
/// sign of a zero maximum (`-0.0 == 0.0`: the first one met wins), so a zero maximum is recomputed in
/// the reference order.
#[inline(always)]
pub fn row_max(x: &[f32]) -> f32 {
    let n = x.len();
    if n > 4 * WL && !n.is_multiple_of(4 * WL) {
        // the remainder as one more full chunk, the last `4·WL` entries (overlapping the chunk
        // before): entries met twice do not change a maximum
        let chunks = x.chunks_exact(4 * WL);
        let last = &x[n - 4 * WL..];
        let a = wide_max_chunks(chunks.map(|c| (c, None)));
        let b = wide_max_chunks(std::iter::once((last, None)));
        let best = if b > a { b } else { a };
        if best == 0.0 {
            return row_max_lanes8(x);
        }
        return best;
    }
    let chunks = x.chunks_exact(4 * WL);
    let rest = chunks.remainder();
    let best = wide_max_chunks(chunks.map(|c| (c, None)));
    // the remainder (up to 63 entries, e.g. a row's interior): 8 lanes, then one by one
    let mut l8 = [best; LANES];
    let rc = rest.chunks_exact(LANES);
    let tail = rc.remainder();
    for ch in rc {
        for (l, &v) in l8.iter_mut().zip(ch) {
            *l = if v > *l { v } else { *l };
        }
    }
    let best = l8
        .iter()
        .chain(tail)
        .copied()
        .fold(best, |m, v| if v > m { v } else { m });
    if best == 0.0 {
        return row_max_lanes8(x);
    }
    best
}

/// The reference form of [`row_max`]: 8 lanes, then the lanes and the remainder in order.
#[inline(always)]
pub fn row_max_lanes8(x: &[f32]) -> f32 {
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

/// Maximum of `x` over the entries with `m > 0` (vectorises); `-inf` if there is none. Bit for bit
/// [`row_max_masked_lanes8`] (see [`row_max`] for why).
#[inline(always)]
pub fn row_max_masked(x: &[f32], m: &[f32]) -> f32 {
    let n = x.len().min(m.len());
    let (xs, ms) = (&x[..n], &m[..n]);
    if n > 4 * WL && !n.is_multiple_of(4 * WL) {
        // as in `row_max`: the remainder as the last full (overlapping) chunk
        let (xc, mc) = (xs.chunks_exact(4 * WL), ms.chunks_exact(4 * WL));
        let last = (&xs[n - 4 * WL..], Some(&ms[n - 4 * WL..]));
        let a = wide_max_chunks(xc.zip(mc).map(|(c, m)| (c, Some(m))));
        let b = wide_max_chunks(std::iter::once(last));
        let best = if b > a { b } else { a };
        if best == 0.0 {
            return row_max_masked_lanes8(x, m);
        }
        return best;
    }
    let xc = xs.chunks_exact(4 * WL);
    let mc = ms.chunks_exact(4 * WL);
    let (xr, mr) = (xc.remainder(), mc.remainder());
    let best = wide_max_chunks(xc.zip(mc).map(|(c, m)| (c, Some(m))));
    let mut l8 = [best; LANES];
    let (xc8, mc8) = (xr.chunks_exact(LANES), mr.chunks_exact(LANES));
    let (xr, mr) = (xc8.remainder(), mc8.remainder());
    for (ch, mch) in xc8.zip(mc8) {
        for ((l, &v), &mv) in l8.iter_mut().zip(ch).zip(mch) {
            let v = if mv > 0.0 { v } else { f32::NEG_INFINITY };
            *l = if v > *l { v } else { *l };
        }
    }
    let mut best = l8
        .iter()
        .copied()
        .fold(best, |a, v| if v > a { v } else { a });
    for (&v, &mv) in xr.iter().zip(mr) {
        if mv > 0.0 && v > best {
            best = v;
        }
    }
    if best == 0.0 {
        return row_max_masked_lanes8(x, m);
    }
    best
}

/// The reference form of [`row_max_masked`] (8 lanes).
#[inline(always)]
pub fn row_max_masked_lanes8(x: &[f32], m: &[f32]) -> f32 {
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

/// Entries per chunk of the first-index searches (a 512-bit register of f32).
const FL: usize = 16;

/// First index `c` with `x[c] == v` (`==` of f32: `-0.0 == 0.0`, NaN equals nothing), 0 if none:
/// `x.iter().position(|&e| e == v).unwrap_or(0)` (kept as [`first_eq_serial`]), with the test done
/// a chunk of 16 at a time (one vector compare) and the chunk that holds it searched in order.
#[inline(always)]
pub fn first_eq(x: &[f32], v: f32) -> usize {
    let chunks = x.chunks_exact(FL);
    let rest = chunks.remainder();
    for (k, ch) in chunks.enumerate() {
        if ch.iter().fold(false, |a, &e| a | (e == v)) {
            return k * FL + ch.iter().position(|&e| e == v).unwrap_or(0);
        }
    }
    let base = x.len() - rest.len();
    rest.iter().position(|&e| e == v).map_or(0, |i| base + i)
}

/// The reference form of [`first_eq`].
#[cfg_attr(not(test), allow(dead_code))]
#[inline(always)]
pub fn first_eq_serial(x: &[f32], v: f32) -> usize {
    x.iter().position(|&e| e == v).unwrap_or(0)
}

/// First index `c` with `m[c] > 0` and `x[c] == v` (0 if none): [`first_masked_serial`] (the first
/// form) a chunk of 16 at a time, as [`first_eq`].
#[inline(always)]
pub fn first_masked(x: &[f32], m: &[f32], v: f32) -> usize {
    let n = x.len().min(m.len());
    let (x, m) = (&x[..n], &m[..n]);
    let hit = |xv: f32, mv: f32| (mv > 0.0) & (xv == v);
    let (xc, mc) = (x.chunks_exact(FL), m.chunks_exact(FL));
    let (xr, mr) = (xc.remainder(), mc.remainder());
    for (k, (ch, mch)) in xc.zip(mc).enumerate() {
        if ch
            .iter()
            .zip(mch)
            .fold(false, |a, (&xv, &mv)| a | hit(xv, mv))
        {
            return k * FL
                + ch.iter()
                    .zip(mch)
                    .position(|(&xv, &mv)| hit(xv, mv))
                    .unwrap_or(0);
        }
    }
    let base = n - xr.len();
    xr.iter()
        .zip(mr)
        .position(|(&xv, &mv)| hit(xv, mv))
        .map_or(0, |i| base + i)
}

/// The reference form of [`first_masked`].
#[cfg_attr(not(test), allow(dead_code))]
#[inline(always)]
pub fn first_masked_serial(x: &[f32], m: &[f32], v: f32) -> usize {
    x.iter()
        .zip(m)
        .position(|(&xv, &mv)| mv > 0.0 && xv == v)
        .unwrap_or(0)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    /// Deterministic pseudo-random values with many ties, signed zeros, NaNs and infinities.
    fn values(n: usize, seed: u64) -> Vec<f32> {
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                match (s >> 33) % 11 {
                    0 => 0.0,
                    1 => -0.0,
                    2 => f32::NAN,
                    3 => -1.5,
                    4 => 2.25,
                    5 => f32::NEG_INFINITY,
                    _ => ((s >> 40) as f32 / (1u64 << 24) as f32) - 0.5,
                }
            })
            .collect()
    }

    #[test]
    fn wide_maxima_equal_the_8_lane_reference_bit_for_bit() {
        let mut cases = 0;
        let lengths: Vec<usize> = (0..=200)
            .chain([255, 256, 257, 638, 640, 1918, 1921, 2000])
            .collect();
        for &n in &lengths {
            for seed in 0..40u64 {
                let mut x = values(n, seed);
                let m: Vec<f32> = values(n, seed + 1000)
                    .iter()
                    .map(|v| if *v > 0.0 { 1.0 } else { 0.0 })
                    .collect();
                // variants where the maximum is a (signed) zero or where everything is negative
                for variant in 0..3 {
                    if variant == 1 {
                        for v in x.iter_mut() {
                            if *v > 0.0 {
                                *v = -*v;
                            }
                        }
                    }
                    if variant == 2 {
                        for v in x.iter_mut() {
                            if *v > -0.4 && *v != 0.0 {
                                *v = -0.75;
                            }
                        }
                    }
                    let (a, b) = (row_max(&x), row_max_lanes8(&x));
                    assert_eq!(
                        a.to_bits(),
                        b.to_bits(),
                        "n={n} seed={seed} variant={variant}"
                    );
                    let (a, b) = (row_max_masked(&x, &m), row_max_masked_lanes8(&x, &m));
                    assert_eq!(
                        a.to_bits(),
                        b.to_bits(),
                        "masked n={n} seed={seed} variant={variant}"
                    );
                    cases += 1;
                }
            }
        }
        assert_eq!(cases, lengths.len() * 40 * 3);
        // the signed-zero case itself: the 8 lanes meet −0 (index 8, lane 0) first, 64 lanes would
        // meet +0 (index 3) first
        let mut z = vec![f32::NEG_INFINITY; 130];
        z[3] = 0.0;
        z[8] = -0.0;
        assert_eq!(row_max(&z).to_bits(), row_max_lanes8(&z).to_bits());
        assert_eq!(row_max(&z).to_bits(), (-0.0f32).to_bits());
    }

    #[test]
    fn chunked_first_indices_equal_the_serial_search() {
        let mut cases = 0;
        for n in (0usize..70).chain([127, 128, 129, 200, 638, 640, 1919, 1920, 2000]) {
            for seed in 0..12u64 {
                let x = values(n, seed);
                let m: Vec<f32> = values(n, seed + 77)
                    .iter()
                    .map(|v| if *v > 0.0 { 1.0 } else { 0.0 })
                    .collect();
                // sought: values present (first, last, ties, ±0), absent, NaN, the maximum
                let mut wanted = vec![0.0, -0.0, 2.25, -1.5, 7.0, f32::NAN, f32::NEG_INFINITY];
                wanted.push(row_max(&x));
                wanted.extend(x.first().copied());
                wanted.extend(x.last().copied());
                for &v in &wanted {
                    assert_eq!(
                        first_eq(&x, v),
                        first_eq_serial(&x, v),
                        "n={n} seed={seed} v={v}"
                    );
                    assert_eq!(
                        first_masked(&x, &m, v),
                        first_masked_serial(&x, &m, v),
                        "masked n={n} seed={seed} v={v}"
                    );
                    // a mask shorter than the row, as `zip` allows
                    let short = &m[..n / 2];
                    assert_eq!(
                        first_masked(&x, short, v),
                        first_masked_serial(&x, short, v)
                    );
                    cases += 1;
                }
            }
        }
        assert!(cases > 7000);
    }
}

//! Statistics shared by the measures (`distance`, `pck`), in their own module so that those
//! modules import one way (`distance` → `pck` → `stats`).

/// Median of a slice (mean of the two middle values for an even count, as numpy); NaN if empty.
pub fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    // Selection, not a sort: O(N), the same order as sorting by `total_cmp`.
    let mut v = values.to_vec();
    let m = v.len() / 2;
    let (below, &mut upper, _) = v.select_nth_unstable_by(m, f64::total_cmp);
    if values.len() % 2 == 1 {
        upper
    } else {
        let lower = below.iter().copied().max_by(f64::total_cmp).expect("m ≥ 1");
        (lower + upper) / 2.0
    }
}

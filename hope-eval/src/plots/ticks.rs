//! Axis ticks a person reads: where they go (1, 2, 5 × 10^k steps; powers of ten on log axes)
//! and how they are written ([`format_tick`]: `1`, `0.5`, `250`, `1e-3`), instead of plotters'
//! defaults (which write `2.0` for 2, and on narrow log axes no ticks or `0000000001`).

use std::ops::Range;

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};

/// How many ticks a linear axis aims at.
pub const LINEAR_TICKS: usize = 6;

/// A log axis shows at least this many ticks: powers of ten, else 1-2-5 steps, else a linear
/// subdivision of the range.
pub const MIN_LOG_TICKS: usize = 3;

/// Values at or beyond these magnitudes are written in scientific notation (`1e-4`, `2e5`).
const PLAIN_RANGE: Range<f64> = 1e-3..1e5;

/// Significant digits a tick label keeps (enough for any 1-2-5 step of a sensible range, few
/// enough to drop binary round-off such as 0.30000000000000004).
const TICK_DIGITS: i32 = 10;

/// `v` as people write a tick label: no trailing zeros or point (`2`, `0.5`), scientific
/// notation outside 0.001–100000 (`1e-4`, `2.5e6`). The label parses back as `v` to
/// [`TICK_DIGITS`] significant digits.
pub fn format_tick(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v == 0.0 { "0".into() } else { v.to_string() };
    }
    let a = v.abs();
    if PLAIN_RANGE.contains(&a) {
        let decimals = (TICK_DIGITS - 1 - a.log10().floor() as i32).clamp(0, 17) as usize;
        trim_zeros(&format!("{v:.decimals$}"))
    } else {
        let s = format!("{:.*e}", (TICK_DIGITS - 1) as usize, v);
        let (mantissa, exponent) = s.split_once('e').unwrap_or((&s, "0"));
        format!("{}e{exponent}", trim_zeros(mantissa))
    }
}

/// `s` (a decimal number) without trailing zeros after its point, nor the point itself.
fn trim_zeros(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

/// The step of about `target` ticks over a span: 1, 2 or 5 × 10^k.
fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span / target.max(1) as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    // The 1-2-5 multiple nearest `raw`.
    let m = raw / magnitude;
    let mantissa = match m {
        m if m < 1.5 => 1.0,
        m if m < 3.0 => 2.0,
        m if m < 7.0 => 5.0,
        _ => 10.0,
    };
    mantissa * magnitude
}

/// Ticks of a linear axis over `lo..=hi`: the multiples of a 1-2-5 step inside it, about
/// `target` of them (a lone `lo` for an empty range).
pub fn linear_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(hi > lo) || !lo.is_finite() || !hi.is_finite() {
        return vec![lo];
    }
    let step = nice_step(hi - lo, target);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    // Each tick from its integer multiple (no accumulated round-off), exact zero kept.
    (first..=last).map(|i| i as f64 * step).collect()
}

/// Ticks of a log axis over `lo..=hi` (both positive): the powers of ten inside it; with fewer
/// than [`MIN_LOG_TICKS`] of them, 1, 2 and 5 times each power; with fewer still, linear ticks.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0) || !(hi > lo) || !hi.is_finite() {
        return vec![lo];
    }
    let decades = (lo.log10().floor() as i32)..=(hi.log10().ceil() as i32);
    for mantissas in [&[1.0][..], &[1.0, 2.0, 5.0]] {
        let ticks: Vec<f64> = decades
            .clone()
            .flat_map(|k| mantissas.iter().map(move |m| m * 10f64.powi(k)))
            .filter(|t| (lo..=hi).contains(t))
            .collect();
        if ticks.len() >= MIN_LOG_TICKS {
            return ticks;
        }
    }
    linear_ticks(lo, hi, LINEAR_TICKS)
        .into_iter()
        .filter(|&t| t > 0.0)
        .collect()
}

/// A linear axis whose only tick marks and grid lines are the given ticks (no light grid).
#[derive(Debug, Clone)]
pub struct TickedAxis {
    range: Range<f64>,
    ticks: Vec<f64>,
}

impl Ranged for TickedAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let span = self.range.end - self.range.start;
        let t = if span != 0.0 {
            (value - self.range.start) / span
        } else {
            0.5
        };
        limit.0 + (t * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> Range<f64> {
        self.range.clone()
    }
}

/// A linear axis over `range` with [`linear_ticks`] (a reversed range, `start > end`, runs the
/// other way: e.g. image rows downwards).
pub fn linear_axis(range: Range<f64>) -> TickedAxis {
    let (lo, hi) = (range.start.min(range.end), range.start.max(range.end));
    let ticks = linear_ticks(lo, hi, LINEAR_TICKS);
    TickedAxis { range, ticks }
}

/// A log axis drawn on log10 of the values: `range` is of the values (positive), the axis runs
/// over their log10, its ticks are [`log_ticks`] (at their log10). Plot `log10(y)` on it and
/// label ticks with [`format_log_tick`].
pub fn log_axis(range: Range<f64>) -> TickedAxis {
    let ticks = log_ticks(range.start, range.end)
        .iter()
        .map(|t| t.log10())
        .collect();
    TickedAxis {
        range: range.start.log10()..range.end.log10(),
        ticks,
    }
}

/// The label of a [`log_axis`] tick at `log10 = v`: the value it stands for, rounded back to
/// the 1-2-5 value it was made from.
pub fn format_log_tick(v: f64) -> String {
    format_tick(10f64.powf(v))
}

/// The width in pixels a label area needs for `labels` in a font of `size` px (DejaVu Sans
/// digits are ~0.64 em wide), with room for the tick marks.
pub fn label_area_width(labels: &[String], size: u32) -> u32 {
    let chars = labels.iter().map(|l| l.chars().count()).max().unwrap_or(1) as f64;
    (chars * 0.64 * size as f64).ceil() as u32 + size + 12
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_numbers_as_people_write_them() {
        for (v, s) in [
            (1.0, "1"),
            (0.5, "0.5"),
            (0.2, "0.2"),
            (2.0, "2"),
            (250.0, "250"),
            (0.1 + 0.2, "0.3"),
            (1e-3, "0.001"),
            (1e-4, "1e-4"),
            (2.5e-7, "2.5e-7"),
            (1e5, "1e5"),
            (-40.0, "-40"),
            (0.0, "0"),
            (12.34, "12.34"),
        ] {
            assert_eq!(format_tick(v), s, "{v}");
            let back: f64 = s.parse().unwrap();
            assert!(
                (back - v).abs() <= 1e-9 * v.abs(),
                "{s} reads as {back}, not {v}"
            );
        }
    }

    #[test]
    fn linear_ticks_are_1_2_5_steps_inside_the_range() {
        assert_eq!(
            linear_ticks(0.0, 100.0, 5),
            [0.0, 20.0, 40.0, 60.0, 80.0, 100.0]
        );
        assert_eq!(linear_ticks(1.0, 12.0, 6), [2.0, 4.0, 6.0, 8.0, 10.0, 12.0]);
        let t = linear_ticks(37.3, 49.6, 6);
        assert_eq!(
            t.iter().map(|&v| format_tick(v)).collect::<Vec<_>>(),
            ["38", "40", "42", "44", "46", "48"]
        );
        assert_eq!(linear_ticks(3.0, 3.0, 6), [3.0]);
    }

    #[test]
    fn log_ticks_fall_back_from_decades_to_1_2_5_to_linear() {
        assert_eq!(log_ticks(3e-3, 4e3), [1e-2, 1e-1, 1.0, 1e1, 1e2, 1e3]);
        assert_eq!(log_ticks(0.3, 40.0), [0.5, 1.0, 2.0, 5.0, 10.0, 20.0]);
        // Half a decade: linear steps, all of them numbers inside the range.
        let narrow = log_ticks(0.45, 0.66);
        assert!(narrow.len() >= MIN_LOG_TICKS, "{narrow:?}");
        assert!(narrow.iter().all(|t| (0.45..=0.66).contains(t)));
        for t in log_ticks(1e-10, 4e-10) {
            let label = format_log_tick(t.log10());
            assert!(label.contains('e'), "{label}");
            assert!((label.parse::<f64>().unwrap() - t).abs() <= 1e-9 * t);
        }
    }
}

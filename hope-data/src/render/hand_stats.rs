//! The real FPHA hands, as measured on the 1,178 `skeleton.txt` files of the release (105,459
//! frames; `shared/data/fpha_hand_stats.json`): per-subject bone lengths, bend-angle and
//! finger-spread percentiles, the wrist's position in the colour camera. The renderer samples its
//! hands from these.

/// Percentile levels of [`BEND_DEG`] and [`SPREAD_DEG`] (p1, p5, p50, p95, p99).
pub const PERCENTILES: [f64; 5] = [0.01, 0.05, 0.5, 0.95, 0.99];

/// Mean bone lengths (mm) per subject (Subject_1 … Subject_6), children 1..20 of the HOPE order:
/// per finger (thumb … little) wrist→MCP, MCP→PIP, PIP→DIP, DIP→TIP. The wrist→MCP and DIP→TIP
/// bones are constant per subject in the release; the others vary frame to frame.
pub const BONE_MM: [[f64; 20]; 6] = [
    [
        15.77, 57.25, 37.48, 28.00, 80.00, 43.75, 30.46, 20.00, 77.00, 49.57, 30.82, 24.00, 73.00,
        44.76, 29.03, 25.00, 76.00, 33.93, 21.91, 22.00,
    ],
    [
        13.91, 59.30, 34.51, 30.00, 74.00, 46.71, 24.34, 18.00, 70.00, 47.32, 27.53, 20.00, 63.00,
        44.48, 21.94, 21.00, 63.00, 36.03, 21.67, 18.00,
    ],
    [
        14.27, 58.29, 39.04, 28.00, 74.00, 54.31, 24.66, 20.00, 69.00, 56.63, 28.20, 22.00, 67.00,
        49.14, 27.93, 22.00, 67.00, 41.18, 22.04, 18.00,
    ],
    [
        13.66, 53.72, 33.99, 29.00, 71.00, 42.72, 27.18, 21.00, 66.00, 43.04, 29.50, 21.00, 65.00,
        39.37, 26.50, 21.00, 63.00, 35.26, 23.88, 18.00,
    ],
    [
        13.71, 52.41, 39.33, 29.00, 74.00, 42.31, 28.02, 22.00, 67.00, 48.06, 32.95, 21.00, 65.00,
        43.70, 31.68, 21.00, 60.00, 37.84, 27.87, 21.00,
    ],
    [
        13.55, 56.60, 42.81, 27.00, 70.00, 45.40, 25.45, 22.00, 67.00, 48.45, 27.36, 22.00, 65.00,
        44.68, 27.37, 21.00, 61.00, 40.20, 22.12, 18.00,
    ],
];

/// Largest per-bone standard deviation (mm) of the varying bones, per subject.
pub const BONE_STD_MAX_MM: [f64; 6] = [5.484, 2.487, 4.393, 4.322, 3.935, 6.237];

/// Bend angle (deg, 0 = straight) between consecutive bones at the MCP, PIP and DIP joints, per
/// finger (thumb … little), at [`PERCENTILES`].
pub const BEND_DEG: [[[f64; 5]; 3]; 5] = [
    [
        [49.7, 63.0, 91.9, 113.7, 126.7],
        [0.0, 0.0, 0.0, 41.9, 57.5],
        [1.0, 3.5, 17.6, 53.5, 73.5],
    ],
    [
        [10.4, 18.1, 47.6, 77.6, 87.3],
        [0.0, 0.0, 0.0, 71.9, 97.6],
        [2.1, 6.5, 35.1, 83.1, 109.5],
    ],
    [
        [4.3, 10.6, 39.1, 67.9, 77.6],
        [0.0, 0.0, 19.4, 85.1, 104.1],
        [2.6, 7.7, 44.8, 85.8, 102.7],
    ],
    [
        [5.0, 10.8, 38.1, 64.7, 77.8],
        [0.0, 0.0, 19.4, 90.6, 110.6],
        [2.5, 8.6, 48.2, 87.3, 104.5],
    ],
    [
        [8.2, 14.7, 40.0, 73.2, 84.4],
        [0.0, 0.0, 0.0, 85.3, 108.6],
        [3.8, 10.2, 51.5, 93.9, 112.3],
    ],
];

/// Angle (deg) between neighbouring proximal phalanges: thumb–index, index–middle, middle–ring,
/// ring–little, at [`PERCENTILES`].
pub const SPREAD_DEG: [[f64; 5]; 4] = [
    [3.1, 6.6, 23.3, 47.4, 65.1],
    [1.1, 2.4, 10.8, 30.2, 44.5],
    [1.0, 2.1, 8.7, 23.0, 32.1],
    [1.2, 2.6, 10.4, 30.0, 39.6],
];

/// Wrist position in the colour camera (mm): mean.
pub const WRIST_MEAN_MM: [f64; 3] = [62.2, 57.5, 355.2];
/// Wrist position in the colour camera (mm): standard deviation per axis.
pub const WRIST_STD_MM: [f64; 3] = [57.4, 57.2, 75.8];
/// Depth of hand joints in the colour camera (mm), 1st and 99th percentile.
pub const HAND_DEPTH_P1_P99_MM: [f64; 2] = [199.7, 630.4];

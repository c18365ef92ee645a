//! The original WESPR experiment's published figures (real Crazyflie flights), as quoted in the
//! method's specification (SPEC §7), for the side-by-side columns of the report tables. Nothing is
//! derived from these; they are printed next to ours so a reader can compare.

/// The original's environment for one of ours: pipelines `env1`…`env3` are its E1…E3, and so
/// are their replays and variants (`env1-replay`, `env1-drag_offset`).
pub fn environment(pipeline: &str) -> Option<usize> {
    match pipeline.split('-').next().unwrap_or(pipeline) {
        "env1" => Some(0),
        "env2" => Some(1),
        "env3" => Some(2),
        _ => None,
    }
}

/// One metric of the original's quantitative comparison table, per environment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Comparison {
    pub metric: &'static str,
    pub base_no_wind: f64,
    pub base_wind: f64,
    pub base_delta: f64,
    pub wespr_no_wind: f64,
    pub wespr_wind: f64,
    pub wespr_delta: f64,
    /// Relative reduction η_r, %.
    pub reduction: f64,
}

const fn row(metric: &'static str, v: [f64; 7]) -> Comparison {
    Comparison {
        metric,
        base_no_wind: v[0],
        base_wind: v[1],
        base_delta: v[2],
        wespr_no_wind: v[3],
        wespr_wind: v[4],
        wespr_delta: v[5],
        reduction: v[6],
    }
}

/// Max Dev, P95 Dev and Fréchet (m) for E1, E2, E3. The original flew E2 and E3 Base with
/// obstacles removed or fans off, because Base collided.
pub const COMPARISON: [[Comparison; 3]; 3] = [
    [
        row("max_dev_m", [0.386, 0.483, 0.199, 0.405, 0.430, 0.082, 58.7]),
        row("p95_dev_m", [0.336, 0.440, 0.171, 0.399, 0.417, 0.072, 57.9]),
        row("frechet_m", [0.337, 0.440, 0.128, 0.307, 0.296, 0.068, 46.9]),
    ],
    [
        row("max_dev_m", [0.297, 0.409, 0.228, 0.297, 0.314, 0.127, 44.3]),
        row("p95_dev_m", [0.293, 0.386, 0.197, 0.284, 0.303, 0.100, 49.5]),
        row("frechet_m", [0.232, 0.211, 0.226, 0.254, 0.301, 0.127, 43.8]),
    ],
    [
        row("max_dev_m", [0.389, 0.464, 0.260, 0.322, 0.332, 0.228, 12.5]),
        row("p95_dev_m", [0.367, 0.442, 0.222, 0.311, 0.327, 0.190, 14.8]),
        row("frechet_m", [0.278, 0.412, 0.250, 0.238, 0.254, 0.158, 36.9]),
    ],
];

/// The original's path table: (length m, mean jerk m/s³, collided) for Base then WESPR.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathFigures {
    pub length_m: f64,
    pub mean_jerk: f64,
    pub collided: bool,
}

pub const PATHS: [[PathFigures; 2]; 3] = [
    [PathFigures { length_m: 2.785, mean_jerk: 1.94, collided: false }, PathFigures { length_m: 3.211, mean_jerk: 1.50, collided: false }],
    [PathFigures { length_m: 3.326, mean_jerk: 1.63, collided: true }, PathFigures { length_m: 3.484, mean_jerk: 1.23, collided: false }],
    [PathFigures { length_m: 2.878, mean_jerk: 1.05, collided: true }, PathFigures { length_m: 3.170, mean_jerk: 1.32, collided: false }],
];

/// Wind-induced penalty (%), (Base, WESPR), for Max Dev, P95 Dev, Fréchet; the original does not
/// say how it aggregated over trials.
pub const PENALTY: [[(&str, f64, f64); 3]; 3] = [
    [("max_dev_m", 51.5, 20.3), ("p95_dev_m", 50.8, 18.0), ("frechet_m", 37.8, 22.1)],
    [("max_dev_m", 76.8, 42.8), ("p95_dev_m", 67.4, 35.1), ("frechet_m", 97.5, 50.0)],
    [("max_dev_m", 66.8, 70.7), ("p95_dev_m", 60.6, 60.9), ("frechet_m", 89.9, 66.2)],
];

/// Where these figures come from, for table notes.
pub const SOURCE: &str = "original: the WESPR paper's real Crazyflie flights (five per path and condition), as quoted in SPEC §7";

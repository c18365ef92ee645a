//! Flight metrics (SPEC §7): tracking deviation, Fréchet distance, jerk, displacement, penalties, intervals.
//!
//! Pure numerics over validated [`Track`]s (time-stamped positions, strictly increasing times); no I/O.

pub mod align;
pub mod deviation;
pub mod displacement;
pub mod energy;
pub mod experiment;
pub mod frechet;
pub mod grid_convergence;
pub mod jerk;
pub mod path;
pub mod penalty;
pub mod stats;
pub mod track;

pub use deviation::{max_dev, nearest_path_deviation, nearest_path_deviations, p95_dev, tracking_deviations};
pub use displacement::{
    Displacement, displacement, frechet_displacement, max_displacement, p95_displacement, pointwise_displacements, relative_reduction,
};
pub use energy::{RotorModel, ThrustSample, induced_power, rotor_energy, thrust_impulse};
pub use frechet::{DEFAULT_FRECHET_MAX_POINTS, FrechetEstimate, discrete_frechet, downsample, downsample_gap_bound, frechet_with_limit};
pub use jerk::{JerkParams, mean_jerk, resample_uniform, savgol_jerk_kernel};
pub use path::{duration, path_length, track_length};
pub use penalty::{displacement_penalty, penalty_mean_of_paired_ratios, penalty_percent, penalty_ratio_of_means};
pub use stats::{
    DEFAULT_BOOTSTRAP_RESAMPLES, Interval, bootstrap_mean_ci, bootstrap_mean_ci95, bootstrap_means, mean, percentile, sample_sd, t_mean_ci,
};
pub use track::{MetricsError, Track};

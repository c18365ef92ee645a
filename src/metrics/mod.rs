//! Flight metrics (SPEC §7): tracking deviation, Fréchet distance, jerk, displacement, penalties, intervals.

//! Snapshots of the velocity during a run: the time-resolved field a drone can fly through,
//! where the mean and RMS only describe it.

use super::kernel::Lattice;

/// Which steps to keep: `count` snapshots, `every` steps apart, the first after `first_step`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameSchedule {
    pub first_step: u64,
    pub every: u64,
    pub count: usize,
}

impl FrameSchedule {
    /// The step after which the last frame is taken: a run must reach it.
    pub fn last_step(&self) -> u64 {
        self.first_step + self.every * (self.count as u64).saturating_sub(1)
    }
}

/// Interior velocities in lattice units, one frame after another, each row-major from the
/// south row.
#[derive(Debug, Clone, PartialEq)]
pub struct Frames {
    pub schedule: FrameSchedule,
    pub nx: usize,
    pub ny: usize,
    pub ux: Vec<f32>,
    pub uy: Vec<f32>,
}

impl Frames {
    pub fn new(schedule: FrameSchedule, nx: usize, ny: usize) -> Frames {
        let cells = schedule.count * nx * ny;
        Frames { schedule, nx, ny, ux: Vec::with_capacity(cells), uy: Vec::with_capacity(cells) }
    }

    pub fn recorded(&self) -> usize {
        self.ux.len() / (self.nx * self.ny)
    }

    /// Keeps the lattice's state if `step` is one of the schedule's (an observer of
    /// [`super::solve_observed`], called after every sample).
    pub fn observe(&mut self, lattice: &Lattice, step: u64) {
        let FrameSchedule { first_step, every, count } = self.schedule;
        if step < first_step || !(step - first_step).is_multiple_of(every) || self.recorded() == count {
            return;
        }
        let (mut rho, mut ux, mut uy) = (vec![0.0f32; self.nx], vec![0.0f32; self.nx], vec![0.0f32; self.nx]);
        for j in 0..self.ny {
            lattice.row_moments(j, &mut rho, &mut ux, &mut uy);
            self.ux.extend_from_slice(&ux);
            self.uy.extend_from_slice(&uy);
        }
    }
}

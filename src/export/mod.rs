//! Exports: wespr artifacts written in other tools' formats, for looking at them there
//! (ParaView, VisIt, meshio) or flying them (a Crazyflie's trajectory memory). An export is a
//! view, not an artifact: it carries no lineage and nothing in wespr reads it back.

pub mod trajectory;
pub mod vtk;

pub use vtk::{write_vtk, write_vtk_file};

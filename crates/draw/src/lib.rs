//! polydem's drawings, which need nothing of a run but its numbers and worlds: charts of
//! series ([`plot`]), pictures of packings with force chains ([`render`], Sec. 2.8's θᵖ and the
//! force network of Sec. 3.3) and ParaView files of states ([`vtk`]).

pub mod plot;
pub mod render;
pub mod vtk;

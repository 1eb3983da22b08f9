//! Reports: a chapter of the thesis computed from a database and written as a markdown page
//! with its figures, so that a user's own sweep gets the same page as the project's study.

pub mod chapter5;
pub mod chapter6;

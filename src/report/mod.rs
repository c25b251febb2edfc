//! Reports for people: rendered pictures of surfaces (and, later, plots and
//! report files).

mod font;
pub mod plot;
pub mod render;

pub use render::{render, render_both, Field, Frame, Image, RenderOptions, View};

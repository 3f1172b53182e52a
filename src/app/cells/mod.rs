//! The notebook's cells: one concept per file, each a [`Cell`].

mod advantages;
mod bias;
mod compare;
mod controls;
#[cfg(not(target_arch = "wasm32"))]
mod experiments;
mod learning;
mod problem;
mod rollout;

pub use advantages::AdvantagesCell;
pub use bias::BiasCell;
pub use compare::{CAVEAT, CompareCell};
pub use controls::{ControlsCell, EPS_LABEL, T_LABEL};
#[cfg(not(target_arch = "wasm32"))]
pub use experiments::ExperimentsCell;
pub use learning::LearningCell;
pub use problem::ProblemCell;
pub use rollout::RolloutCell;

use super::live::LiveState;
use super::runner::Runner;
use super::settings::Settings;

/// Below this width (points: a phone) rows of controls stack and cell titles are body-sized:
/// a slider with its value, a combo box and a header do not wrap, and one that runs past the
/// screen widens every cell below it.
pub const NARROW: f32 = 560.0;

/// Whether `ui` is narrower than [`NARROW`].
pub fn narrow(ui: &egui::Ui) -> bool {
    ui.available_width() < NARROW
}

/// A row of controls: wrapped where there is room, one under the other below [`NARROW`].
pub fn controls_row<R>(ui: &mut egui::Ui, add: impl FnOnce(&mut egui::Ui) -> R) -> R {
    if narrow(ui) {
        ui.vertical(add).inner
    } else {
        ui.horizontal_wrapped(add).inner
    }
}

/// What a cell may read and change while it draws.
pub struct CellCtx<'a> {
    pub live: &'a LiveState,
    pub runner: &'a mut Runner,
    pub settings: &'a mut Settings,
    pub md: &'a mut egui_commonmark::CommonMarkCache,
    /// Requests from cells to the app (open Rerun, record, restart).
    pub requests: &'a mut Vec<super::Request>,
    /// What the lesson's step asks of the cells (the problem cell takes its setup).
    pub lesson: &'a mut super::lesson::LessonRequests,
    /// Plain PPO and partial GAE side by side, while the compare cell runs them.
    pub compare: &'a mut Option<super::compare::Comparison>,
}

/// One cell of the notebook: a title, a short explanation (Markdown) and its widgets.
pub trait Cell {
    /// Stable id (persisted open/closed state).
    fn id(&self) -> &'static str;
    fn title(&self) -> &'static str;
    fn explanation(&self) -> &'static str;
    fn ui(&mut self, ui: &mut egui::Ui, cx: &mut CellCtx);
}

/// The cells in notebook order.
pub fn all() -> Vec<Box<dyn Cell>> {
    #[allow(unused_mut)]
    let mut cells: Vec<Box<dyn Cell>> = vec![
        Box::new(ProblemCell::default()),
        Box::new(ControlsCell::default()),
        Box::new(AdvantagesCell),
        Box::new(BiasCell),
        Box::new(LearningCell),
        Box::new(RolloutCell),
        Box::new(CompareCell),
    ];
    // Reads sweep folders from the disk: the desktop build only.
    #[cfg(not(target_arch = "wasm32"))]
    cells.push(Box::new(ExperimentsCell::default()));
    cells
}

#[cfg(test)]
mod tests {
    use crate::app::math::{formulas, parses};

    #[test]
    fn every_formula_of_the_notebook_is_in_the_typeset_subset() {
        let mut texts: Vec<&str> = super::all().iter().map(|c| c.explanation()).collect();
        for s in &crate::app::lesson::STEPS {
            texts.extend([s.see, s.try_this, s.notice]);
        }
        let mut n = 0;
        for text in texts {
            for f in formulas(text) {
                assert_eq!(parses(f), Ok(()), "{f}");
                n += 1;
            }
        }
        // The problem cell's two display equations, the bias cell's, and the inline ones.
        assert!(
            n >= 20,
            "only {n} formulas: were the texts' `$` marks lost?"
        );
    }
}

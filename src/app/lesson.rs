//! The guided lesson: the notebook as seven steps, each with what you see, one thing to try
//! (the step sets the sliders up for it), and what to notice and why, tied to the paper's
//! equations and to what pgae measured. The step is in the settings (`#lesson=3` in the
//! page's URL), so a lecturer can link one; free exploration is the lesson closed.

use crate::gae::{Bootstrap, PartialRule};

/// What a step sets up in the problem cell's made-up trajectory (cell 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProblemSetup {
    pub gamma: f32,
    pub gae_lambda: f32,
    pub horizon: usize,
    pub partial: usize,
    pub bootstrap: Bootstrap,
}

/// What a step sets up: the problem cell, or the training run (T, ε on CartPole).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setup {
    Problem(ProblemSetup),
    Training { horizon: usize, partial: usize },
    Nothing,
}

/// One step of the lesson.
pub struct Step {
    pub title: &'static str,
    /// The cell the step is about (its id): opened and scrolled to.
    pub cell: &'static str,
    pub see: &'static str,
    pub try_this: &'static str,
    pub notice: &'static str,
    pub setup: Setup,
}

const fn problem(horizon: usize, partial: usize, gae_lambda: f32, bootstrap: Bootstrap) -> Setup {
    Setup::Problem(ProblemSetup {
        gamma: 0.99,
        gae_lambda,
        horizon,
        partial,
        bootstrap,
    })
}

/// The steps, in order (`#lesson=1` is the first).
pub const STEPS: [Step; 7] = [
    Step {
        title: "Truncation bias appears where a window cuts an episode",
        cell: "problem",
        see: "Cell 1's made-up trajectory in a single window of T = 64 steps. The truncated GAE (blue dots) lies on the full-episode GAE (vermillion line) wherever the window holds the episode's end (step 49): $B_t$, the green line, is 0.",
        try_this: "Drag **T** down to 16, so that windows end at steps 15, 31 and 47, before the episode does.",
        notice: "$B_t$ rises before every cut: a step near a window's end sees only $T - t$ steps ahead, and what happens after the cut is missing from its advantage. Steps whose window holds the episode's end are exact, however short the window.",
        setup: problem(64, 64, 0.95, Bootstrap::Value),
    },
    Step {
        title: "The bias shrinks by γλ with each step back from the window's end (Eq. 19)",
        cell: "problem",
        see: "Windows of T = 16 with γ = 0.99, λ = 0.95: the bias reaches back across most of each window.",
        try_this: "Lower **λ** to 0.5.",
        notice: "Eq. 19: $$B_t = (\\gamma\\lambda)^{T-t} \\cdot B_T$$ With γλ ≈ 0.94 the gap shrinks slowly with each step back from the cut; with γλ ≈ 0.5 it halves with each step, and only the last few steps of a window are biased. λ trades this bias against variance (step 6).",
        setup: problem(16, 16, 0.95, Bootstrap::Value),
    },
    Step {
        title: "ε trims the biased tail and carries it into the next window",
        cell: "problem",
        see: "Plain PPO (ε = T = 16): every step of every window is trained on, biased tails included.",
        try_this: "Drag **ε** to 8 and read the line above the plot.",
        notice: "Partial GAE trains on the first ε advantages only (every step up to an episode's end within the window too) and starts the next window at the first step it did not use: the tail is not thrown away, it is trained on later with a longer look-ahead. The mean $|B_t|$ over the steps used drops, because the steps nearest each cut are no longer used from that window.",
        setup: problem(16, 16, 0.95, Bootstrap::Value),
    },
    Step {
        title: "A zero bootstrap and the critic's value",
        cell: "problem",
        see: "T = 16, ε = 8, the window's last step bootstrapped with the critic's value $V(s_{T+1})$ (CleanRL, Stable-Baselines3).",
        try_this: "Switch **bootstrap** to zero (the paper's Eq. 12 and its authors' code).",
        notice: "With zero, $B_T$ also holds the whole missing return $\\gamma V(s_{T+1})$, so the tail of every window is far more biased (here, at T = 16 and ε = 8, the mean $|B_t|$ over the steps used goes from 0.82 to 1.51), and trimming it with ε removes more. This is the mechanism pgae's factorial study tests: the paper's setting uses a zero bootstrap, and pgae's own studies found partial GAE's effect there and none with the critic's value (docs/results.md).",
        setup: problem(16, 8, 0.95, Bootstrap::Value),
    },
    Step {
        title: "The bias a real training run measures follows Eq. 19",
        cell: "bias",
        see: "CartPole training with T = 32 and ε = 16 (the step restarts the run with these). Cell 4's bars are the measured mean $|B_t|$ by position in the window, from episodes that ended; the curve is Eq. 19 fitted to them.",
        try_this: "Let it train for half a minute, then tick **log scale**.",
        notice: "On a log scale Eq. 19 is a straight line: the bars fall by the same factor with each step back from the window's end, and the fitted decay is compared with γλ (0.98 × 0.8 = 0.784 with CartPole's tuned settings). The vertical line at ε marks the positions left of it, the ones trained on.",
        setup: Setup::Training {
            horizon: 32,
            partial: 16,
        },
    },
    Step {
        title: "The variance of Â grows with the look-ahead (Eq. 24)",
        cell: "bias",
        see: "The lower plot of cell 4: the variance of the advantages by position.",
        try_this: "Compare the first positions of the window with the last.",
        notice: "The advantage at position $t$ sums $T - t$ discounted TD errors, so the early positions, which look furthest ahead, vary most: the price a long window pays for its small bias. ε keeps the low-bias head of each window; how the two balance in real runs is measured, not assumed, in docs/results.md.",
        setup: Setup::Nothing,
    },
    Step {
        title: "Does it help?",
        cell: "compare",
        see: "Cell 7 trains plain PPO (ε = T = 32) and partial GAE (ε = 16) on CartPole at once, same seed and budget, and overlays their learning curves and their measured $|B_t|$ by position.",
        try_this: "Press **Train both** and watch the two curves; then change the seed in cell 2 and train both again.",
        notice: "Partial GAE's mean $|B_t|$ over the positions it trains on is smaller: it leaves out the biased tail. Whether its return is higher depends on the seed: one seed is a demonstration, not a result, since runs of one setting differ from seed to seed by more than partial GAE's effect. pgae's answer comes from declared studies (10 seeds a cell, a paired test fixed before the runs, Holm's correction): with the paper's zero bootstrap partial GAE helped on Walker2d, and with the critic's value it did not (docs/results.md, \"Should I use partial GAE?\").",
        setup: Setup::Training {
            horizon: 32,
            partial: 16,
        },
    },
];

/// The step for a 1-based number, if there is one.
pub fn step(n: usize) -> Option<&'static Step> {
    n.checked_sub(1).and_then(|i| STEPS.get(i))
}

/// What a step asks of the app this frame: the problem cell's sliders (taken by that cell) and
/// the cell to open and scroll to.
#[derive(Debug, Default)]
pub struct LessonRequests {
    pub problem: Option<ProblemSetup>,
    /// A cell id, opened and scrolled to while drawing this frame.
    pub focus: Option<&'static str>,
    /// The step whose setup was applied last (a link, the stored settings, or the buttons
    /// change `Settings::lesson`; a step is set up once each time it is entered).
    entered: Option<usize>,
    /// The step's cell, kept in view while the cells above it grow (their plots appear as
    /// data arrives), until the reader scrolls, clicks or types, or [`FOCUS_HOLD_S`] pass.
    hold: Option<(&'static str, f64)>,
}

/// At most this long (seconds) a step's cell is held in view after the step is entered: in a
/// page opened at `#lesson=7` the plots of cells 3–5 appear over the first seconds and would
/// otherwise push cell 7 out of the screen it was scrolled to.
pub const FOCUS_HOLD_S: f64 = 20.0;

impl LessonRequests {
    /// The cell to open and scroll to this frame: the step's just entered, then the same one
    /// each frame until `reader_moved` (the reader's own scroll, click or key) or
    /// [`FOCUS_HOLD_S`] after `now` (seconds, egui's clock) first saw it.
    pub fn take_focus(&mut self, now: f64, reader_moved: bool) -> Option<&'static str> {
        if let Some(c) = self.focus.take() {
            self.hold = Some((c, now + FOCUS_HOLD_S));
            return Some(c);
        }
        match self.hold {
            Some((c, until)) if now < until && !reader_moved => Some(c),
            _ => {
                self.hold = None;
                None
            }
        }
    }

    /// Sets up the step `settings.lesson` names if it was not entered yet; returns whether
    /// the training run must restart (its T or ε changed).
    pub fn enter(&mut self, settings: &mut super::settings::Settings) -> bool {
        if settings.lesson == self.entered {
            return false;
        }
        self.entered = settings.lesson;
        let Some(step) = settings.lesson.and_then(step) else {
            return false;
        };
        self.focus = Some(step.cell);
        match step.setup {
            Setup::Problem(p) => self.problem = Some(p),
            Setup::Training { .. } => {
                if let Some((h, e)) =
                    training_change(&step.setup, settings.horizon, settings.partial)
                {
                    settings.horizon = h;
                    settings.partial = e;
                    return true;
                }
            }
            Setup::Nothing => {}
        }
        false
    }
}

/// The lesson's panel at the top of the notebook: the step, its three parts, Previous / Next
/// and the way out to free exploration (or back in).
pub fn panel(
    ui: &mut egui::Ui,
    settings: &mut super::settings::Settings,
    md: &mut egui_commonmark::CommonMarkCache,
) {
    let Some(n) = settings.lesson.filter(|n| step(*n).is_some()) else {
        ui.horizontal_wrapped(|ui| {
            if ui
                .button("▶ Start the guided lesson")
                .on_hover_text("seven steps through truncation bias and partial GAE")
                .clicked()
            {
                settings.lesson = Some(1);
            }
        });
        return;
    };
    let s = step(n).expect("checked above");
    egui::Frame::group(ui.style())
        .fill(ui.visuals().faint_bg_color)
        .inner_margin(10.0)
        .show(ui, |ui| {
            ui.horizontal_wrapped(|ui| {
                ui.label(
                    egui::RichText::new(format!("Lesson · step {n} of {}", STEPS.len())).strong(),
                );
                ui.heading(s.title);
            });
            for (head, text) in [
                ("What you see", s.see),
                ("Try this", s.try_this),
                ("What to notice, and why", s.notice),
            ] {
                super::math::markdown(ui, md, &format!("**{head}.** {text}"));
            }
            ui.horizontal_wrapped(|ui| {
                if ui
                    .add_enabled(n > 1, egui::Button::new("◀ Previous"))
                    .clicked()
                {
                    settings.lesson = Some(n - 1);
                }
                if ui
                    .add_enabled(n < STEPS.len(), egui::Button::new("Next ▶"))
                    .clicked()
                {
                    settings.lesson = Some(n + 1);
                }
                ui.separator();
                if ui
                    .button("Free exploration")
                    .on_hover_text("close the lesson; the cells stay as they are")
                    .clicked()
                {
                    settings.lesson = None;
                }
                ui.weak(format!("this step's link: #lesson={n}"));
            });
        });
}

/// The training settings a step asks for, if they differ from these.
pub fn training_change(
    setup: &Setup,
    horizon: usize,
    partial: PartialRule,
) -> Option<(usize, PartialRule)> {
    match *setup {
        Setup::Training {
            horizon: h,
            partial: e,
        } if (h, PartialRule::Fixed(e)) != (horizon, partial) => Some((h, PartialRule::Fixed(e))),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_step_names_a_cell_of_the_notebook_and_keeps_eps_within_t() {
        let ids: Vec<&str> = crate::app::cells::all().iter().map(|c| c.id()).collect();
        for (i, s) in STEPS.iter().enumerate() {
            assert!(ids.contains(&s.cell), "step {}: no cell {}", i + 1, s.cell);
            for text in [s.see, s.try_this, s.notice] {
                assert!(text.len() > 10, "step {}: a part is missing", i + 1);
            }
            match s.setup {
                Setup::Problem(p) => assert!(1 <= p.partial && p.partial <= p.horizon),
                Setup::Training { horizon, partial } => assert!(1 <= partial && partial <= horizon),
                Setup::Nothing => {}
            }
        }
        assert!(step(0).is_none() && step(8).is_none());
        assert_eq!(step(1).unwrap().title, STEPS[0].title);
    }

    #[test]
    fn a_step_holds_its_cell_in_view_until_the_reader_moves() {
        let mut l = LessonRequests {
            focus: Some("compare"),
            ..Default::default()
        };
        assert_eq!(l.take_focus(1.0, false), Some("compare"));
        assert_eq!(l.take_focus(2.0, false), Some("compare"));
        assert_eq!(l.take_focus(2.5, true), None, "the reader scrolled");
        assert_eq!(l.take_focus(3.0, false), None, "and it stays let go");
        l.focus = Some("bias");
        assert_eq!(l.take_focus(10.0, false), Some("bias"));
        assert_eq!(
            l.take_focus(10.0 + FOCUS_HOLD_S + 0.1, false),
            None,
            "held at most so long"
        );
    }
}

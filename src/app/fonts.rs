//! The app's fonts: egui's Ubuntu-Light (text) and Hack (monospace, and the fallback for the
//! few symbols Ubuntu lacks: ‖ ↺ ⇥ ⬇ ▶ ●, used on the control buttons). The desktop build keeps
//! egui's emoji fonts behind them; the browser build leaves those out (0.74 MB of wasm), so
//! every symbol the UI writes must be in one of these two fonts.

use egui::{FontDefinitions, FontFamily};
#[cfg(target_arch = "wasm32")]
use {egui::FontData, std::sync::Arc};

/// The font set described in the module docs.
pub fn definitions() -> FontDefinitions {
    #[cfg(not(target_arch = "wasm32"))]
    let mut defs = FontDefinitions::default();
    #[cfg(target_arch = "wasm32")]
    let mut defs = {
        let mut d = FontDefinitions::empty();
        d.font_data.insert(
            "Ubuntu-Light".into(),
            Arc::new(FontData::from_static(epaint_default_fonts::UBUNTU_LIGHT)),
        );
        d.font_data.insert(
            "Hack".into(),
            Arc::new(FontData::from_static(epaint_default_fonts::HACK_REGULAR)),
        );
        d.families
            .insert(FontFamily::Proportional, vec!["Ubuntu-Light".into()]);
        d.families.insert(
            FontFamily::Monospace,
            vec!["Hack".into(), "Ubuntu-Light".into()],
        );
        d
    };
    // Hack right after Ubuntu-Light in proportional text.
    let prop = defs.families.entry(FontFamily::Proportional).or_default();
    prop.retain(|f| f != "Hack");
    let at = prop
        .iter()
        .position(|f| f == "Ubuntu-Light")
        .map_or(0, |i| i + 1);
    prop.insert(at, "Hack".into());
    defs
}

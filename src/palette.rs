//! The one palette of pgae's figures (a leaf: no imports, compiled for the page too).

/// The colours of the configurations, in order, in every figure of a sweep (the report's
/// PNG/SVG plots, report.rrd, the app's Experiments cell) and the notebook's cells
/// (`app::plot_style`): Okabe and Ito's colour-blind-safe palette ("Color Universal Design",
/// 2008), its black as a mid grey so that it reads on a dark background too. Blue and
/// vermillion first: the pair every colour-vision deficiency tells apart.
pub const PALETTE: [[u8; 3]; 8] = [
    [0, 114, 178],
    [213, 94, 0],
    [0, 158, 115],
    [230, 159, 0],
    [86, 180, 233],
    [204, 121, 167],
    [240, 228, 66],
    [136, 136, 136],
];

//! rliable's performance profiles across tasks with their stratified-bootstrap bands.

use super::*;

/// rliable's performance profiles: per ε rule, the fraction of runs (tasks pooled) whose
/// normalized score exceeds τ, for τ from 0 to past the largest score.
pub(crate) fn performance_profiles(
    plots: &Path,
    n: &pgae::experiments::Normalized,
) -> Result<bool> {
    if n.by_rule.is_empty() {
        return Ok(false);
    }
    let mut all: Vec<f64> = n
        .by_rule
        .iter()
        .flat_map(|(_, p)| p.iter().flatten().copied())
        .collect();
    all.sort_by(f64::total_cmp);
    let max = all.last().copied().unwrap_or(1.0).max(1.0);
    // A task whose plain PPO barely beats the random policy gives a few huge scores: cut the
    // τ axis past 90 % of the scores (and say how many lie beyond) rather than squeeze the
    // profiles into its left edge.
    let p90 = all[(all.len() * 9 / 10).min(all.len() - 1)];
    let hi = (max * 1.05).min((p90 * 1.25).max(2.0)).max(1.2);
    let beyond = all.iter().filter(|s| **s > hi).count();
    let taus: Vec<f64> = (0..=200).map(|i| hi * i as f64 / 200.0).collect();
    let runs: usize = n
        .by_rule
        .iter()
        .map(|(_, p)| p.iter().map(|v| v.len()).sum::<usize>())
        .max()
        .unwrap_or(0);
    let bands: Vec<Option<Vec<(f64, f64)>>> = n
        .by_rule
        .iter()
        .enumerate()
        .map(|(k, (_, per))| {
            let tasks: Vec<Vec<f64>> = per.iter().filter(|v| !v.is_empty()).cloned().collect();
            pgae::experiments::stats::performance_profile_band(
                &tasks,
                &taus,
                super::super::AGGREGATE_REPS,
                23 + k as u64,
            )
        })
        .collect();
    figure!(plots, "profiles".to_string(), (900, 520), |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "Performance profiles over {} tasks (≤ {runs} runs per ε; 0 = random, 1 = plain PPO){}",
                    n.tasks.len(),
                    if beyond > 0 {
                        format!("; {beyond} of {} scores beyond τ = {hi:.1}", all.len())
                    } else {
                        String::new()
                    }
                ),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..hi, 0.0..1.02)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("normalized score τ")
            .y_desc("fraction of runs with score > τ")
            .draw()
            .map_err(err)?;
        // The 95 % stratified-bootstrap bands first, under every line (rliable's shading).
        for (k, b) in bands.iter().enumerate() {
            if let Some(b) = b {
                let mut poly: Vec<(f64, f64)> =
                    taus.iter().zip(b).map(|(t, (_, hi))| (*t, *hi)).collect();
                poly.extend(taus.iter().zip(b).rev().map(|(t, (lo, _))| (*t, *lo)));
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        poly,
                        palette(k).mix(0.15).filled(),
                    )))
                    .map_err(err)?;
            }
        }
        for (k, (rule, per)) in n.by_rule.iter().enumerate() {
            let ys = pgae::experiments::stats::performance_profile(per, &taus);
            let count: usize = per.iter().map(|v| v.len()).sum();
            // A rule whose runs scored exactly as an earlier one's is drawn under it: say so.
            let same = n
                .by_rule
                .iter()
                .enumerate()
                .find(|(j, (_, q))| *j != k && q == per)
                .map(|(j, (r, _))| {
                    let side = if j < k { "under" } else { "over" };
                    format!("; the same scores as ε = {r}, drawn {side} it")
                })
                .unwrap_or_default();
            let label = format!("ε = {rule} ({count} runs{same})");
            labelled_line(&mut chart, taus.iter().copied().zip(ys), &label, palette(k))?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        // Say what the shading is, or why there is none.
        let note = if bands.iter().any(Option::is_some) {
            format!(
                "shaded: 95 % stratified-bootstrap bands ({} resamples of the runs within each task)",
                super::super::AGGREGATE_REPS
            )
        } else {
            format!(
                "no bands: a task has fewer than {} runs of an ε",
                pgae::experiments::stats::MIN_SEEDS_FOR_BOOTSTRAP
            )
        };
        root.draw(&Text::new(
            note,
            (100, 445),
            ("sans-serif", 14).into_font().color(&BLACK.mix(0.7)),
        ))
        .map_err(err)?;
    });
    Ok(true)
}

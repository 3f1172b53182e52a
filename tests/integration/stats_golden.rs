//! pgae's statistics against scipy and rliable 1.2.0: the values `tests/golden/gen_stats.py`
//! recorded (exact statistics to 1e-6; bootstrap intervals, whose random draws differ, to the
//! tolerance the file states).

use pgae::experiments::stats::{self, Aggregate};
use serde_json::Value;

fn golden() -> Value {
    let text = include_str!("../golden/stats.json");
    serde_json::from_str(text).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

fn vecf(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(f).collect()
}

fn close(a: f64, b: f64, tol: f64, what: &str) {
    assert!(
        (a - b).abs() <= tol * b.abs().max(1.0),
        "{what}: pgae {a} vs reference {b}"
    );
}

#[test]
fn tests_match_scipy() {
    let g = golden();
    for (k, t) in g["tests"].as_array().unwrap().iter().enumerate() {
        let (x, y) = (vecf(&t["x"]), vecf(&t["y"]));
        for (name, r) in [
            ("paired_t", stats::paired_t(&x, &y)),
            ("welch_t", stats::welch_t(&x, &y)),
            ("wilcoxon", stats::wilcoxon(&x, &y)),
        ] {
            let want = vecf(&t[name]);
            close(
                r.statistic,
                want[0],
                1e-6,
                &format!("case {k} {name} statistic"),
            );
            close(r.p, want[1], 1e-6, &format!("case {k} {name} p"));
        }
    }
    let adj = stats::holm(&vecf(&g["holm"]["p"]));
    for (a, b) in adj.iter().zip(vecf(&g["holm"]["adjusted"])) {
        close(*a, b, 1e-9, "holm");
    }
}

#[test]
fn quantiles_intervals_and_trimmed_means_match_scipy() {
    let g = golden();
    for q in g["t_quantiles"].as_array().unwrap() {
        let q = vecf(q);
        close(
            stats::t_quantile(q[0], q[1]),
            q[2],
            1e-6,
            &format!("t.ppf({}, {})", q[0], q[1]),
        );
    }
    for w in g["wilson"].as_array().unwrap() {
        let w = vecf(w);
        let (lo, hi) = stats::wilson(w[0] as usize, w[1] as usize);
        close(lo, w[2], 1e-9, "wilson low");
        close(hi, w[3], 1e-9, "wilson high");
        assert!((0.0..=1.0).contains(&lo) && (0.0..=1.0).contains(&hi));
    }
    for t in g["trim_mean"].as_array().unwrap() {
        close(stats::iqm(&vecf(&t[0])), f(&t[1]), 1e-12, "trim_mean");
    }
}

#[test]
fn aggregates_and_their_bootstrap_match_rliable() {
    let g = golden();
    let scores: Vec<Vec<f64>> = g["scores_a"].as_array().unwrap().iter().map(vecf).collect();
    let other: Vec<Vec<f64>> = g["scores_b"].as_array().unwrap().iter().map(vecf).collect();
    let reps = g["bootstrap_reps"].as_u64().unwrap() as usize;
    let tol = 0.02;
    for a in Aggregate::ALL {
        let want = &g["aggregate"][a.name()];
        close(a.of(&scores), f(&want["value"]), 1e-9, a.name());
        let (lo, hi) = stats::stratified_bootstrap(&scores, |s| a.of(s), reps, 7).unwrap();
        let ci = vecf(&want["ci"]);
        assert!(
            (lo - ci[0]).abs() < tol && (hi - ci[1]).abs() < tol,
            "{}: [{lo}, {hi}] vs rliable's [{}, {}]",
            a.name(),
            ci[0],
            ci[1]
        );
    }
    let (p, ci) = stats::probability_of_improvement_ci(&scores, &other, reps, 7);
    let want = &g["probability_of_improvement"];
    close(p, f(&want["value"]), 1e-9, "probability of improvement");
    let (lo, hi) = ci.unwrap();
    let wci = vecf(&want["ci"]);
    assert!(
        (lo - wci[0]).abs() < tol && (hi - wci[1]).abs() < tol,
        "P(X > Y): [{lo}, {hi}] vs rliable's {wci:?}"
    );
    let taus = vecf(&g["profile"]["taus"]);
    for (a, b) in stats::performance_profile(&scores, &taus)
        .iter()
        .zip(vecf(&g["profile"]["fraction"]))
    {
        close(*a, b, 1e-12, "performance profile");
    }
    // The band: rliable's 95 % stratified-bootstrap interval at each τ. The fractions move in
    // steps of one run in 40, so each end is compared to within one step.
    let band = stats::performance_profile_band(&scores, &taus, reps, 11).unwrap();
    let want = &g["profile"]["ci"];
    let (wlo, whi) = (vecf(&want[0]), vecf(&want[1]));
    assert_eq!(band.len(), taus.len());
    for (i, (lo, hi)) in band.iter().enumerate() {
        let step = 1.0 / 40.0 + 1e-9;
        assert!(
            (lo - wlo[i]).abs() <= step && (hi - whi[i]).abs() <= step,
            "profile band at τ = {}: [{lo}, {hi}] vs rliable's [{}, {}]",
            taus[i],
            wlo[i],
            whi[i]
        );
        assert!(*lo <= *hi);
    }
    // A band that cannot fail to be wide is no check: at some τ it is strictly inside [0, 1].
    assert!(
        band.iter()
            .any(|(lo, hi)| *lo > 0.0 && *hi < 1.0 && lo < hi)
    );
}

//! `_BiasProbe`: the trainer's bias tracker fed a foreign PPO's rollouts, and its summary as a dict.

use super::*;

/// The bias probe: see `pgae.BiasProbe`.
#[pyclass(name = "_BiasProbe", unsendable)]
pub(super) struct PyBiasProbe {
    probe: BiasProbe,
    #[cfg(feature = "rerun")]
    sink: Option<pgae::telemetry::rerun_sink::RerunLogger>,
}

pub(super) fn opt_array<'py>(
    py: Python<'py>,
    xs: &[Option<f64>],
) -> Bound<'py, numpy::PyArray1<f64>> {
    xs.iter()
        .map(|x| x.unwrap_or(f64::NAN))
        .collect::<Vec<_>>()
        .into_pyarray(py)
}

pub(super) fn summary_dict<'py>(
    py: Python<'py>,
    s: &gae::BiasSummary,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("samples", s.count)?;
    d.set_item("mean_abs_bias", s.mean_abs_bias)?;
    d.set_item("mean_bias", s.mean_bias)?;
    d.set_item("fitted_decay", s.fitted_decay)?;
    d.set_item("gamma_lambda", s.gamma_lambda)?;
    d.set_item("mean_bias_by_position", opt_array(py, &s.mean_by_position))?;
    d.set_item(
        "mean_abs_bias_by_position",
        opt_array(py, &s.mean_abs_by_position),
    )?;
    d.set_item(
        "sem_abs_bias_by_position",
        opt_array(py, &s.sem_abs_by_position),
    )?;
    d.set_item(
        "count_by_position",
        s.count_by_position.clone().into_pyarray(py),
    )?;
    d.set_item("eq19_by_position", opt_array(py, &s.theory_by_position))?;
    d.set_item("eq19_anchor", s.theory_anchor)?;
    Ok(d)
}

#[pymethods]
impl PyBiasProbe {
    #[new]
    #[pyo3(signature = (gamma, lam, horizon, partial, rerun, name))]
    fn new(
        gamma: f32,
        lam: f32,
        horizon: usize,
        partial: Option<usize>,
        rerun: Option<&str>,
        name: &str,
    ) -> PyResult<Self> {
        let probe = BiasProbe::new(gamma, lam, horizon, partial.unwrap_or(horizon))
            .map_err(|e| gae_error(e, 1, false, &|s| s.to_string()))?;
        #[cfg(feature = "rerun")]
        let sink = match rerun {
            None => None,
            Some(spec) => {
                use pgae::telemetry::rerun_sink::{LogOptions, RerunLogger, RerunTarget};
                let target: RerunTarget = spec.parse().map_err(|e: String| {
                    value_error(format!(
                        "rerun={spec:?}: {e} (in Python: rerun=\"spawn\", \"save=run.rrd\" or \
                         \"connect=HOST:PORT\")"
                    ))
                })?;
                Some(
                    RerunLogger::new(&target, name, LogOptions::for_run(1, horizon))
                        .map_err(value_error)?,
                )
            }
        };
        #[cfg(not(feature = "rerun"))]
        if rerun.is_some() {
            let _ = name;
            return Err(value_error("this build of pgae has no Rerun sink"));
        }
        Ok(Self {
            probe,
            #[cfg(feature = "rerun")]
            sink,
        })
    }

    #[pyo3(signature = (reward, value, next_value, terminated, truncated, advantage, used))]
    #[allow(clippy::too_many_arguments)]
    fn update(
        &mut self,
        reward: F32s<'_>,
        value: F32s<'_>,
        next_value: F32s<'_>,
        terminated: Flags<'_>,
        truncated: Flags<'_>,
        advantage: F32s<'_>,
        used: Option<numpy::PyReadonlyArray1<'_, i64>>,
    ) -> PyResult<()> {
        let shape = reward.shape().to_vec();
        let (t, n) = rows_cols("rewards", &shape)?;
        let two_d = shape.len() == 2;
        if t != self.probe.horizon {
            return Err(value_error(format!(
                "`rewards` has {t} rows, but the probe's horizon is {}: feed one rollout of T \
                 steps per call",
                self.probe.horizon
            )));
        }
        for (name, s) in [
            ("values", value.shape()),
            ("next_values", next_value.shape()),
            ("terminated", terminated.shape()),
            ("truncated", truncated.shape()),
            ("advantages", advantage.shape()),
        ] {
            same_shape(name, s, "rewards", &shape)?;
        }
        let used: Option<Vec<usize>> = match &used {
            None => None,
            Some(u) => Some(
                u.as_slice()
                    .map_err(|_| value_error("`used` must be C-contiguous"))?
                    .iter()
                    .enumerate()
                    .map(|(e, &x)| {
                        usize::try_from(x).map_err(|_| {
                            value_error(format!("`used`[{e}] = {x}: a count of steps, >= 0"))
                        })
                    })
                    .collect::<PyResult<_>>()?,
            ),
        };
        let r = ProbeRollout {
            num_envs: n,
            reward: slice("rewards", &reward)?,
            value: slice("values", &value)?,
            next_value: slice("next_values", &next_value)?,
            terminated: slice("terminated", &terminated)?,
            truncated: slice("truncated", &truncated)?,
            advantage: slice("advantages", &advantage)?,
            used: used.as_deref(),
        };
        let name = |s: &str| -> String {
            match s {
                "reward" => "rewards",
                "value" => "values",
                "next_value" => "next_values",
                "advantage" => "advantages",
                other => other,
            }
            .to_string()
        };
        let (ev, report) = self.probe.observe(&r).map_err(|e| match e {
            GaeError::Partial { partial, horizon } => value_error(format!(
                "`used` holds {partial}, more than the horizon T = {horizon}"
            )),
            e => gae_error(e, n, two_d, &name),
        })?;
        #[cfg(feature = "rerun")]
        if let Some(sink) = &mut self.sink {
            sink.log(&pgae::events::Event::Rollout(Box::new(ev)));
            sink.log_bias(self.probe.horizon, self.probe.partial, &report);
        }
        #[cfg(not(feature = "rerun"))]
        let _ = (ev, report);
        Ok(())
    }

    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.probe.summary();
        let d = summary_dict(py, &s.overall)?;
        d.set_item("rollouts", s.rollouts)?;
        d.set_item("steps", s.steps)?;
        d.set_item("dropped_episodes", s.dropped_episodes)?;
        d.set_item("horizon", self.probe.horizon)?;
        d.set_item("partial", self.probe.partial)?;
        d.set_item(
            "advantage_variance_by_position",
            opt_array(py, &s.advantage_variance_by_position),
        )?;
        d.set_item(
            "advantage_mean_by_position",
            opt_array(py, &s.advantage_mean_by_position),
        )?;
        d.set_item(
            "advantage_count_by_position",
            s.advantage_count_by_position.into_pyarray(py),
        )?;
        d.set_item("recent", summary_dict(py, &s.recent)?)?;
        Ok(d)
    }

    /// Sends what the Rerun sink buffered; False where it could not.
    fn flush(&mut self) -> bool {
        #[cfg(feature = "rerun")]
        if let Some(s) = &mut self.sink {
            return s.flush();
        }
        true
    }
}

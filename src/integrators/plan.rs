//! Output times of a run.

/// Sorted, distinct output times in [0, t_end], ending at t_end \[t_s\].
#[derive(Clone, Debug, PartialEq)]
pub struct OutputPlan {
    times: Vec<f64>,
}

impl OutputPlan {
    /// A plan from any times in [0, t_end] (sorted, deduplicated, t_end appended).
    /// `t_end` must be finite and > 0 and each time finite (validated by the caller).
    pub fn new(mut times: Vec<f64>, t_end: f64) -> Self {
        times.retain(|&t| (0.0..=t_end).contains(&t));
        times.push(t_end);
        times.sort_by(f64::total_cmp);
        times.dedup();
        Self { times }
    }

    /// `count` equally spaced times from 0 to t_end inclusive.
    pub fn uniform(t_end: f64, count: usize) -> Self {
        let count = count.max(2);
        let times = (0..count)
            .map(|i| t_end * i as f64 / (count - 1) as f64)
            .collect();
        Self::new(times, t_end)
    }

    /// t = 0 and times spaced logarithmically from `t_first` to `t_end`, `per_decade` per
    /// decade (t_end included): the outputs of a long compaction run, which approaches h_inf
    /// slowly (`--log-times`). `t_first >= t_end` gives just 0 and t_end.
    pub fn logarithmic(t_end: f64, t_first: f64, per_decade: usize) -> Self {
        let mut times = vec![0.0];
        if t_first < t_end && t_first > 0.0 {
            let decades = (t_end / t_first).log10();
            let count = (decades * per_decade.max(1) as f64).ceil().max(1.0) as usize;
            times.extend(
                (0..count).map(|i| t_first * 10f64.powf(decades * i as f64 / count as f64)),
            );
        }
        Self::new(times, t_end)
    }

    /// The output times.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// The end time.
    pub fn t_end(&self) -> f64 {
        *self.times.last().expect("a plan always holds t_end")
    }

    /// The first output time after `t0` (t_end if none) \[t_s\]: it sets the scale of an implicit
    /// integrator's first step.
    pub fn first_after(&self, t0: f64) -> f64 {
        self.times
            .iter()
            .copied()
            .find(|&t| t > t0)
            .unwrap_or(self.t_end())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_is_sorted_clipped_and_ends_at_t_end() {
        let p = OutputPlan::new(vec![3.0, 0.5, 5.0, 0.5, 0.0], 4.0);
        assert_eq!(p.times(), &[0.0, 0.5, 3.0, 4.0]);
        assert_eq!(
            OutputPlan::uniform(1.0, 5).times(),
            &[0.0, 0.25, 0.5, 0.75, 1.0]
        );
        let log = OutputPlan::logarithmic(1e4, 0.1, 10);
        assert_eq!(log.times().len(), 1 + 50 + 1);
        assert_eq!((log.times()[1], log.t_end()), (0.1, 1e4));
        assert!((log.times()[11] - 1.0).abs() < 1e-12);
    }
}

//! Output times of a run.

/// Sorted, distinct output times in [0, t_end], ending at t_end [t_s].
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

    /// The output times.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// The end time.
    pub fn t_end(&self) -> f64 {
        *self.times.last().expect("a plan always holds t_end")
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
    }
}

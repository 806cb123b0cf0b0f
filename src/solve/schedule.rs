//! Piecewise-linear input schedules.
//!
//! A schedule is either a constant or a list of points `(t, v)` with non-decreasing times. Between
//! points the value is interpolated linearly; before the first point the first value holds and after
//! the last point the last value holds. Two points at the same time make a step: just before that
//! time the earlier value holds, from that time on the later one.
//!
//! Integrators evaluate a schedule on a step `[t0, t1]` that never crosses a breakpoint with
//! [`Side::Right`] everywhere except at the step's end, where they take [`Side::Left`], the limit
//! from below. A step that ends exactly at a jump therefore sees only the value before the jump,
//! and the next step only the value after it, which makes the integral of a step input exact.

use super::SolveError;

/// Which one-sided value to take at a time where a schedule jumps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The limit from below: the value just before a jump.
    Left,
    /// The value from the jump on (schedules are right-continuous).
    Right,
}

/// A piecewise-linear function of time.
#[derive(Clone, Debug, PartialEq)]
pub enum Schedule {
    Constant(f64),
    /// Points `(t, v)` with non-decreasing `t`; never empty.
    Points(Vec<(f64, f64)>),
}

impl Schedule {
    /// A schedule through `points`, which must be non-empty, finite and have non-decreasing times.
    pub fn from_points(points: Vec<(f64, f64)>) -> Result<Schedule, SolveError> {
        if points.is_empty() {
            return Err(SolveError::EmptySchedule);
        }
        for (k, &(t, v)) in points.iter().enumerate() {
            if !t.is_finite() || !v.is_finite() {
                return Err(SolveError::PointNotFinite { point: k + 1, t, v });
            }
        }
        for (k, w) in points.windows(2).enumerate() {
            if w[1].0 < w[0].0 {
                return Err(SolveError::TimesDecrease { point: k + 2, t: w[1].0, t_before: w[0].0 });
            }
        }
        Ok(Schedule::Points(points))
    }

    /// A constant schedule, which must be finite.
    pub fn constant(value: f64) -> Result<Schedule, SolveError> {
        if value.is_finite() {
            Ok(Schedule::Constant(value))
        } else {
            Err(SolveError::ValueNotFinite(value))
        }
    }

    /// Parses the command-line form `t0:v0,t1:v1,...`, or a single number for a constant.
    pub fn parse_cli(text: &str) -> Result<Schedule, SolveError> {
        let text = text.trim();
        if let Ok(v) = text.parse::<f64>() {
            return Schedule::constant(v);
        }
        let mut points = Vec::new();
        for part in text.split(',') {
            let (t, v) =
                part.split_once(':').ok_or_else(|| SolveError::NotAPoint { part: part.to_string() })?;
            let t: f64 = t.trim().parse().map_err(|_| SolveError::TimeNotANumber {
                time: t.trim().to_string(),
                part: part.to_string(),
            })?;
            let v: f64 = v.trim().parse().map_err(|_| SolveError::ValueNotANumber {
                value: v.trim().to_string(),
                part: part.to_string(),
            })?;
            points.push((t, v));
        }
        Schedule::from_points(points)
    }

    /// The value at `t` (right-continuous at steps).
    pub fn value(&self, t: f64) -> f64 {
        self.value_at(t, Side::Right)
    }

    /// The value at `t`, taking the given one-sided limit where the schedule jumps.
    pub fn value_at(&self, t: f64, side: Side) -> f64 {
        let pts = match self {
            Schedule::Constant(v) => return *v,
            Schedule::Points(p) => p,
        };
        let first = pts[0];
        let last = pts[pts.len() - 1];
        match side {
            Side::Right => {
                if t < first.0 {
                    return first.1;
                }
                if t >= last.0 {
                    return last.1;
                }
            }
            Side::Left => {
                if t <= first.0 {
                    return first.1;
                }
                if t > last.0 {
                    return last.1;
                }
            }
        }
        // The segment [pts[k-1], pts[k]] that contains t on the requested side: for Right, the first
        // point strictly after t; for Left, the first point at or after t.
        let k = match side {
            Side::Right => pts.partition_point(|p| p.0 <= t),
            Side::Left => pts.partition_point(|p| p.0 < t),
        };
        let (t0, v0) = pts[k - 1];
        let (t1, v1) = pts[k];
        if t1 <= t0 {
            return if side == Side::Right { v1 } else { v0 };
        }
        let s = (t - t0) / (t1 - t0);
        v0 + s * (v1 - v0)
    }

    /// The times where the schedule has a kink or a jump: every point's time, once, sorted.
    pub fn breakpoints(&self) -> Vec<f64> {
        match self {
            Schedule::Constant(_) => Vec::new(),
            Schedule::Points(p) => {
                let mut ts: Vec<f64> = p.iter().map(|p| p.0).collect();
                ts.dedup();
                ts
            }
        }
    }

    /// The integral of the schedule from `a` to `b` (exact for piecewise-linear functions), used by
    /// the tests as an independent result.
    pub fn integral(&self, a: f64, b: f64) -> f64 {
        let mut cuts = vec![a];
        cuts.extend(self.breakpoints().into_iter().filter(|&t| t > a && t < b));
        cuts.push(b);
        cuts.windows(2)
            .map(|w| {
                0.5 * (w[1] - w[0]) * (self.value_at(w[0], Side::Right) + self.value_at(w[1], Side::Left))
            })
            .sum()
    }
}

/// One schedule per input of a system, in the system's input order.
#[derive(Clone, Debug, PartialEq)]
pub struct Inputs {
    pub schedules: Vec<Schedule>,
    breakpoints: Vec<f64>,
}

impl Inputs {
    pub fn new(schedules: Vec<Schedule>) -> Inputs {
        let mut breakpoints: Vec<f64> = schedules.iter().flat_map(|s| s.breakpoints()).collect();
        breakpoints.sort_by(f64::total_cmp);
        breakpoints.dedup();
        Inputs { schedules, breakpoints }
    }

    /// Constant inputs at the given values.
    pub fn constants(values: &[f64]) -> Inputs {
        Inputs::new(values.iter().map(|&v| Schedule::Constant(v)).collect())
    }

    pub fn len(&self) -> usize {
        self.schedules.len()
    }

    pub fn is_empty(&self) -> bool {
        self.schedules.is_empty()
    }

    /// Every input's value at `t` on the given side.
    pub fn eval(&self, t: f64, side: Side, u: &mut [f64]) {
        for (u, s) in u.iter_mut().zip(&self.schedules) {
            *u = s.value_at(t, side);
        }
    }

    /// The sorted, distinct breakpoints of all schedules.
    pub fn breakpoints(&self) -> &[f64] {
        &self.breakpoints
    }

    /// The first breakpoint strictly after `t + tol`, if any.
    pub fn next_breakpoint(&self, t: f64, tol: f64) -> Option<f64> {
        let k = self.breakpoints.partition_point(|&b| b <= t + tol);
        self.breakpoints.get(k).copied()
    }

    /// The times after the start where input `k` steps (its left and right values differ): a
    /// jam's onset, a load step.
    pub fn steps_of(&self, k: usize) -> Vec<f64> {
        let s = &self.schedules[k];
        s.breakpoints()
            .into_iter()
            .filter(|&t| t > 0.0 && s.value_at(t, Side::Left) != s.value_at(t, Side::Right))
            .collect()
    }

    /// True when some schedule jumps at `t` (its left and right values differ).
    pub fn jumps_at(&self, t: f64) -> bool {
        self.schedules.iter().any(|s| s.value_at(t, Side::Left) != s.value_at(t, Side::Right))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_after_the_start_only() {
        let jam = Schedule::from_points(vec![(0.0, 0.0), (20.0, 0.0), (20.0, 1e5)]).unwrap();
        let ramp = Schedule::from_points(vec![(0.0, 0.0), (5.0, 0.0), (15.0, 1.0)]).unwrap();
        let at_start = Schedule::from_points(vec![(0.0, 0.0), (0.0, 1.0)]).unwrap();
        let inputs = Inputs::new(vec![jam, ramp, at_start, Schedule::Constant(3.0)]);
        assert_eq!(inputs.steps_of(0), vec![20.0]);
        assert!(
            inputs.steps_of(1).is_empty() && inputs.steps_of(2).is_empty() && inputs.steps_of(3).is_empty()
        );
    }

    #[test]
    fn holds_the_end_values_and_interpolates() {
        let s = Schedule::from_points(vec![(1.0, 2.0), (3.0, 6.0)]).unwrap();
        assert_eq!(s.value(0.0), 2.0);
        assert_eq!(s.value(2.0), 4.0);
        assert_eq!(s.value(5.0), 6.0);
        assert_eq!(s.value_at(1.0, Side::Left), 2.0);
        assert_eq!(s.value_at(3.0, Side::Left), 6.0);
        assert_eq!(s.breakpoints(), vec![1.0, 3.0]);
    }

    #[test]
    fn equal_times_make_a_step() {
        let s = Schedule::from_points(vec![(0.0, 0.0), (20.0, 0.0), (20.0, 77000.0)]).unwrap();
        assert_eq!(s.value(19.999), 0.0);
        assert_eq!(s.value(20.0), 77000.0);
        assert_eq!(s.value_at(20.0, Side::Left), 0.0);
        assert_eq!(s.value(25.0), 77000.0);
        assert_eq!(s.breakpoints(), vec![0.0, 20.0]);
        assert!((s.integral(0.0, 30.0) - 770000.0).abs() < 1e-9);
    }

    #[test]
    fn a_step_at_the_first_point() {
        let s = Schedule::from_points(vec![(1.0, 0.0), (1.0, 5.0)]).unwrap();
        assert_eq!(s.value(0.5), 0.0);
        assert_eq!(s.value_at(1.0, Side::Left), 0.0);
        assert_eq!(s.value(1.0), 5.0);
        assert_eq!(s.value(2.0), 5.0);
    }

    #[test]
    fn rejects_decreasing_times() {
        let e = Schedule::from_points(vec![(0.0, 0.0), (2.0, 1.0), (1.0, 1.0)]).unwrap_err().to_string();
        assert!(e.contains("point 3 is at t = 1 after point 2 at t = 2"), "{e}");
        assert!(Schedule::from_points(vec![]).is_err());
    }

    #[test]
    fn parses_the_command_line_form() {
        assert_eq!(Schedule::parse_cli("3.5").unwrap(), Schedule::Constant(3.5));
        assert_eq!(
            Schedule::parse_cli("0:0, 1:0,1:2").unwrap(),
            Schedule::Points(vec![(0.0, 0.0), (1.0, 0.0), (1.0, 2.0)])
        );
        assert!(Schedule::parse_cli("0:0,x:1").unwrap_err().to_string().contains("`x`"));
        assert!(Schedule::parse_cli("0-1").is_err());
    }

    #[test]
    fn inputs_merge_breakpoints() {
        let i = Inputs::new(vec![
            Schedule::Constant(1.0),
            Schedule::from_points(vec![(0.0, 0.0), (2.0, 1.0)]).unwrap(),
            Schedule::from_points(vec![(1.0, 0.0), (2.0, 1.0)]).unwrap(),
        ]);
        assert_eq!(i.breakpoints(), &[0.0, 1.0, 2.0]);
        assert_eq!(i.next_breakpoint(0.0, 1e-12), Some(1.0));
        assert_eq!(i.next_breakpoint(2.0, 1e-12), None);
    }
}

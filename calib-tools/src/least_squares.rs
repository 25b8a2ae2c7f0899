//! The Levenberg–Marquardt loop that the homography and hand-eye refinements share.
//!
//! A problem supplies its residuals and their Jacobian at the current parameters and says how a
//! step is applied (plain addition for a homography's entries, a perturbation on SE(3) for
//! hand-eye poses). The normal equations are accumulated and solved in faer.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};

/// Iteration limits of the solver.
#[derive(Debug, Clone, Copy)]
pub struct LevenbergMarquardt {
    /// Most iterations.
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction.
    pub relative_tolerance: f64,
    /// Starting damping λ, relative to the diagonal of JᵀJ (Marquardt's scaling).
    pub initial_damping: f64,
}

impl Default for LevenbergMarquardt {
    fn default() -> Self {
        Self {
            max_iterations: 30,
            relative_tolerance: 1e-7,
            initial_damping: 1e-3,
        }
    }
}

/// A nonlinear least-squares problem over some parameter type `P`.
pub trait LeastSquaresProblem {
    /// The parameters being refined.
    type Params: Clone;

    /// How many parameters a step has.
    fn step_len(&self) -> usize;

    /// Accumulates `JᵀJ` (`step_len`² entries, symmetric) and `Jᵀr` at `params` and returns
    /// the cost `½·Σ r²`.
    fn normal_equations(&self, params: &Self::Params, jtj: &mut Mat<f64>, jtr: &mut Mat<f64>) -> f64;

    /// The cost `½·Σ r²` alone.
    fn cost(&self, params: &Self::Params) -> f64;

    /// `params ⊞ step`.
    fn apply_step(&self, params: &Self::Params, step: &[f64]) -> Self::Params;
}

/// The outcome of a refinement.
#[derive(Debug, Clone)]
pub struct Refined<P> {
    /// The refined parameters (the start, if no step lowered the cost).
    pub params: P,
    /// Final cost `½·Σ r²`.
    pub cost: f64,
    /// Iterations run.
    pub iterations: usize,
}

impl LevenbergMarquardt {
    /// Refines `start` by damped Gauss–Newton steps; never returns parameters worse than the
    /// start.
    pub fn minimise<Problem: LeastSquaresProblem>(
        &self,
        problem: &Problem,
        start: Problem::Params,
    ) -> Refined<Problem::Params> {
        let n = problem.step_len();
        let mut params = start;
        let mut jtj = Mat::<f64>::zeros(n, n);
        let mut jtr = Mat::<f64>::zeros(n, 1);
        let mut cost = problem.normal_equations(&params, &mut jtj, &mut jtr);
        let mut damping = self.initial_damping;
        let mut iterations = 0;
        while iterations < self.max_iterations && cost > 0.0 {
            iterations += 1;
            let Some(step) = damped_step(&jtj, &jtr, damping) else {
                damping *= 10.0;
                continue;
            };
            let candidate = problem.apply_step(&params, &step);
            let candidate_cost = problem.cost(&candidate);
            if candidate_cost.is_finite() && candidate_cost < cost {
                let decrease = (cost - candidate_cost) / cost;
                params = candidate;
                cost = problem.normal_equations(&params, &mut jtj, &mut jtr);
                damping = (damping / 10.0).max(1e-12);
                if decrease < self.relative_tolerance {
                    break;
                }
            } else {
                damping *= 4.0;
                if !damping.is_finite() {
                    break;
                }
            }
        }
        Refined {
            params,
            cost,
            iterations,
        }
    }
}

/// Solves `(JᵀJ + λ·(diag(JᵀJ) + ε·I)) δ = −Jᵀr` (Marquardt's scaling, with a floor `ε` for
/// directions the data do not constrain); `None` if the system is not positive definite.
fn damped_step(jtj: &Mat<f64>, jtr: &Mat<f64>, damping: f64) -> Option<Vec<f64>> {
    let n = jtj.nrows();
    let mut system = jtj.clone();
    for i in 0..n {
        system[(i, i)] += damping * (jtj[(i, i)] + 1e-9);
    }
    let cholesky = system.llt(Side::Lower).ok()?;
    let mut rhs = jtr.clone();
    for i in 0..n {
        rhs[(i, 0)] = -rhs[(i, 0)];
    }
    let step = cholesky.solve(&rhs);
    let step: Vec<f64> = (0..n).map(|i| step[(i, 0)]).collect();
    step.iter().all(|v| v.is_finite()).then_some(step)
}

/// Adds one residual block's contribution `JᵢᵀJᵢ` and `Jᵢᵀrᵢ` to the normal equations: `jacobian`
/// holds `rows` rows of `step_len` entries each, row-major.
pub fn accumulate(jtj: &mut Mat<f64>, jtr: &mut Mat<f64>, jacobian: &[f64], residuals: &[f64]) {
    let n = jtj.nrows();
    for (row, &r) in jacobian.chunks_exact(n).zip(residuals) {
        for a in 0..n {
            if row[a] == 0.0 {
                continue;
            }
            jtr[(a, 0)] += row[a] * r;
            for b in a..n {
                jtj[(a, b)] += row[a] * row[b];
            }
        }
    }
}

/// Copies the upper triangle of `jtj` into the lower one, after [`accumulate`] filled only the
/// upper.
pub fn symmetrise(jtj: &mut Mat<f64>) {
    let n = jtj.nrows();
    for a in 0..n {
        for b in 0..a {
            jtj[(a, b)] = jtj[(b, a)];
        }
    }
}

/// Clears the normal equations before a new accumulation.
pub fn clear(jtj: &mut Mat<f64>, jtr: &mut Mat<f64>) {
    jtj.fill(0.0);
    jtr.fill(0.0);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fits y = a·exp(b·x) to exact data from a poor start: the solver must find (a, b).
    struct ExponentialFit {
        xs: Vec<f64>,
        ys: Vec<f64>,
    }

    impl LeastSquaresProblem for ExponentialFit {
        type Params = [f64; 2];

        fn step_len(&self) -> usize {
            2
        }

        fn normal_equations(&self, p: &[f64; 2], jtj: &mut Mat<f64>, jtr: &mut Mat<f64>) -> f64 {
            clear(jtj, jtr);
            for (&x, &y) in self.xs.iter().zip(&self.ys) {
                let e = (p[1] * x).exp();
                accumulate(jtj, jtr, &[e, p[0] * x * e], &[p[0] * e - y]);
            }
            symmetrise(jtj);
            self.cost(p)
        }

        fn cost(&self, p: &[f64; 2]) -> f64 {
            self.xs
                .iter()
                .zip(&self.ys)
                .map(|(&x, &y)| 0.5 * (p[0] * (p[1] * x).exp() - y).powi(2))
                .sum()
        }

        fn apply_step(&self, p: &[f64; 2], step: &[f64]) -> [f64; 2] {
            [p[0] + step[0], p[1] + step[1]]
        }
    }

    #[test]
    fn finds_the_parameters_of_exact_data() {
        let xs: Vec<f64> = (0..20).map(|i| f64::from(i) * 0.1).collect();
        let ys = xs.iter().map(|x| 2.5 * (-1.3 * x).exp()).collect();
        let problem = ExponentialFit { xs, ys };
        let refined = LevenbergMarquardt::default().minimise(&problem, [1.0, 0.0]);
        assert!((refined.params[0] - 2.5).abs() < 1e-6, "{:?}", refined.params);
        assert!((refined.params[1] + 1.3).abs() < 1e-6, "{:?}", refined.params);
        assert!(refined.cost < 1e-12);
    }
}

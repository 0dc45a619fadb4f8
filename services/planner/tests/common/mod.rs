//! A linear test system with a known finite-horizon optimum, shared by the integration tests.
#![allow(dead_code)]

use std::sync::atomic::{AtomicUsize, Ordering};

use mb2c_msgs::{Layout, SetpointBounds, Setpoints};
use mb2c_planner::{BatchDynamics, DynamicsRollout, PlanInput, QuadraticCost, RolloutDims, RolloutError, StepView};
use nalgebra::{DMatrix, DVector};

/// x' = A x + B (a − a_ref): the state is a deviation, the action absolute setpoints.
pub struct Linear {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub a_ref: Vec<f64>,
    pub zones: usize,
    /// If set, every action fed to the model is checked against these bounds.
    pub check: Option<SetpointBounds>,
    pub violations: AtomicUsize,
    pub actions_seen: AtomicUsize,
}

impl Linear {
    /// Two zones, two states; coupled, stable, with different gains for heating and cooling.
    pub fn two_zone() -> Self {
        let a = DMatrix::from_row_slice(2, 2, &[0.9, 0.05, 0.05, 0.85]);
        let b = DMatrix::from_row_slice(2, 4, &[0.3, 0.15, 0.02, 0.0, 0.0, 0.03, 0.25, 0.12]);
        Self {
            a,
            b,
            a_ref: vec![20.25, 24.45, 20.25, 24.45],
            zones: 2,
            check: None,
            violations: AtomicUsize::new(0),
            actions_seen: AtomicUsize::new(0),
        }
    }

    /// One zone, one state.
    pub fn one_zone() -> Self {
        Self {
            a: DMatrix::from_row_slice(1, 1, &[0.9]),
            b: DMatrix::from_row_slice(1, 2, &[0.3, 0.15]),
            a_ref: vec![20.25, 24.45],
            zones: 1,
            check: None,
            violations: AtomicUsize::new(0),
            actions_seen: AtomicUsize::new(0),
        }
    }

    pub fn checking(mut self, bounds: SetpointBounds) -> Self {
        self.check = Some(bounds);
        self
    }

    pub fn cost(&self, q: f64, r: f64) -> QuadraticCost {
        let s = self.a.nrows();
        QuadraticCost {
            state_weights: vec![q; s],
            state_target: vec![0.0; s],
            action_weights: vec![r; self.b.ncols()],
            action_target: self.a_ref.clone(),
        }
    }

    /// The optimal action sequence of Σ_{t<H} x_{t+1}ᵀQx_{t+1} + u_tᵀRu_t from `x0`, by the
    /// backward Riccati recursion (u = a − a_ref), as absolute setpoints.
    pub fn lqr_sequence(&self, q: f64, r: f64, horizon: usize, x0: &[f64]) -> Vec<Vec<f64>> {
        let (s, m) = (self.a.nrows(), self.b.ncols());
        let qm = DMatrix::<f64>::identity(s, s) * q;
        let rm = DMatrix::<f64>::identity(m, m) * r;
        let mut p = DMatrix::<f64>::zeros(s, s);
        let mut gains = Vec::with_capacity(horizon);
        for _ in 0..horizon {
            let mm = &qm + &p;
            let btm = self.b.transpose() * &mm;
            let k = (&rm + &btm * &self.b).try_inverse().expect("R + BᵀMB is positive definite") * (&btm * &self.a);
            p = self.a.transpose() * &mm * &self.a - self.a.transpose() * &mm * &self.b * &k;
            gains.push(k);
        }
        gains.reverse();
        let mut x = DVector::from_column_slice(x0);
        gains
            .iter()
            .map(|k| {
                let u = -(k * &x);
                x = &self.a * &x + &self.b * &u;
                u.iter().zip(&self.a_ref).map(|(u, r)| u + r).collect()
            })
            .collect()
    }

    pub fn step_state(&self, x: &[f64], action: &[f64]) -> Vec<f64> {
        let x = DVector::from_column_slice(x);
        let u = DVector::from_iterator(action.len(), action.iter().zip(&self.a_ref).map(|(a, r)| a - r));
        (&self.a * x + &self.b * u).iter().copied().collect()
    }
}

impl BatchDynamics for Linear {
    fn dims(&self) -> RolloutDims {
        RolloutDims {
            state: self.a.nrows(),
            action: self.b.ncols(),
            environment: Layout::new(self.zones).environment_dim(),
        }
    }

    fn step(&mut self, view: &mut StepView<'_>) -> Result<(), RolloutError> {
        let (a, b, a_ref, check) = (&self.a, &self.b, &self.a_ref, self.check);
        let (violations, seen) = (&self.violations, &self.actions_seen);
        view.par_for_each_sample(|_, state, action, _env, next| {
            if let Some(bounds) = check {
                seen.fetch_add(1, Ordering::Relaxed);
                let sp = Setpoints {
                    heating_c: action.chunks_exact(2).map(|p| f64::from(p[0])).collect(),
                    cooling_c: action.chunks_exact(2).map(|p| f64::from(p[1])).collect(),
                };
                if bounds.validate(&sp, sp.zones()).is_err() {
                    violations.fetch_add(1, Ordering::Relaxed);
                }
            }
            for (i, n) in next.iter_mut().enumerate() {
                let mut v = 0.0;
                for (j, &x) in state.iter().enumerate() {
                    v += a[(i, j)] * f64::from(x);
                }
                for (j, &u) in action.iter().enumerate() {
                    v += b[(i, j)] * (f64::from(u) - a_ref[j]);
                }
                *n = v as f32;
            }
        });
        Ok(())
    }
}

/// Owned buffers for a plan input over the linear system (zero weather, everyone present).
pub struct Problem {
    pub state: Vec<f32>,
    pub env: Vec<f32>,
    pub occupied: Vec<bool>,
    pub zones: usize,
    pub bounds: SetpointBounds,
}

impl Problem {
    pub fn new(state: &[f64], horizon: usize, zones: usize, bounds: SetpointBounds) -> Self {
        Self {
            state: state.iter().map(|&v| v as f32).collect(),
            env: vec![0.0; horizon * Layout::new(zones).environment_dim()],
            occupied: vec![true; horizon * zones],
            zones,
            bounds,
        }
    }
    pub fn input(&self, step: u64) -> PlanInput<'_> {
        PlanInput {
            step,
            state: &self.state,
            forecast_env: &self.env,
            occupied: &self.occupied,
            bounds: self.bounds,
            zones: self.zones,
            clock: None,
        }
    }
}

pub fn model(system: Linear) -> DynamicsRollout<Linear> {
    DynamicsRollout::new(system)
}

pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

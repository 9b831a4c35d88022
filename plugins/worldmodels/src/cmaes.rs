//! CMA-ES (Hansen 2016, "The CMA Evolution Strategy: A Tutorial"), in ask/tell form.
//!
//! [`CmaEs::ask`] samples a population `x_k = m + σ · B D z_k` (`z_k ~ N(0, I)`, `C = B D² Bᵀ`);
//! [`CmaEs::tell`] takes their fitness (lower is better), moves the mean to the weighted
//! recombination of the best `μ`, and adapts the evolution paths, the full covariance matrix
//! (rank-one and rank-μ updates) and the step size (cumulative step-size adaptation). The
//! eigendecomposition of `C` is refreshed lazily, as the tutorial recommends, so the `O(n³)` cost is
//! amortised over several generations.
//!
//! With a separable (diagonal) covariance — sep-CMA-ES (Ros & Hansen 2008) — `C` is a
//! diagonal, `B = I`, the covariance learning rates are scaled by `(n + 2) / 3`, and each
//! generation costs `O(λ n)`: what a controller of thousands of parameters needs.
//!
//! The random stream is a seeded ChaCha8, its normal samples `rand_distr`'s `StandardNormal`
//! (no cached values, so the stream position is the whole state); the whole state (including the stream position) can be
//! written with [`CmaEs::save`] and restored with [`CmaEs::load`], after which the run continues
//! bit-identically.

use crate::eigen::symmetric_eigen;
use anyhow::{ensure, Context};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rlrt_nn::Tensors;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The strategy parameters, derived from the dimension and population size (tutorial, Table 1).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Params {
    n: usize,
    lambda: usize,
    mu: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    cc: f64,
    cs: f64,
    c1: f64,
    cmu: f64,
    damps: f64,
    chi_n: f64,
    /// A diagonal covariance (sep-CMA-ES).
    #[serde(default)]
    separable: bool,
}

impl Params {
    fn new(n: usize, lambda: usize, separable: bool) -> Params {
        let nf = n as f64;
        let mu = lambda / 2;
        let raw: Vec<f64> = (0..mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - ((i + 1) as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let cc = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let cs = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let c1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
        let cmu =
            (1.0 - c1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
        // sep-CMA-ES learns n variances instead of n² covariances: faster rates (Ros & Hansen).
        let (c1, cmu) = if separable {
            let scale = (nf + 2.0) / 3.0;
            let c1 = (c1 * scale).min(1.0);
            (c1, (cmu * scale).min(1.0 - c1))
        } else {
            (c1, cmu)
        };
        let damps = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + cs;
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        Params {
            n,
            lambda,
            mu,
            weights,
            mu_eff,
            cc,
            cs,
            c1,
            cmu,
            damps,
            chi_n,
            separable,
        }
    }
}

/// The default population size for dimension `n`: `4 + ⌊3 ln n⌋`.
pub fn default_population(n: usize) -> usize {
    4 + (3.0 * (n.max(1) as f64).ln()).floor() as usize
}

/// The scalar part of the state (the vectors and matrices are in `cmaes.safetensors`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Scalars {
    params: Params,
    sigma: f64,
    generation: u64,
    evaluations: u64,
    eigen_generation: u64,
    rng: ChaCha8Rng,
    /// Samples asked and not yet told (their `y` are the array `asked` in `cmaes.safetensors`).
    #[serde(default)]
    asked: usize,
}

/// A CMA-ES optimiser (minimises).
#[derive(Debug, Clone)]
pub struct CmaEs {
    p: Params,
    mean: Vec<f64>,
    sigma: f64,
    /// Covariance, row-major `n × n` (its diagonal alone, `n`, when separable).
    c: Vec<f64>,
    /// Eigenvectors of `C` as columns, row-major `n × n` (empty when separable: `B = I`).
    b: Vec<f64>,
    /// Square roots of the eigenvalues of `C`.
    d: Vec<f64>,
    pc: Vec<f64>,
    ps: Vec<f64>,
    generation: u64,
    evaluations: u64,
    eigen_generation: u64,
    rng: ChaCha8Rng,
    /// The `z` and `y = B D z` of the last `ask`, kept for `tell`.
    asked: Vec<Vec<f64>>,
}

/// Summary of one generation, returned by [`CmaEs::tell`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Generation {
    /// Generation number (1 for the first `tell`).
    pub generation: u64,
    /// Best fitness of the generation (lowest).
    pub best: f64,
    /// Mean fitness of the generation.
    pub mean: f64,
    /// The step size after the update.
    pub sigma: f64,
}

impl CmaEs {
    /// A new optimiser starting at `mean` with step size `sigma` and `lambda` samples per
    /// generation (at least 2), seeded with `seed`.
    pub fn new(mean: Vec<f64>, sigma: f64, lambda: usize, seed: u64) -> anyhow::Result<CmaEs> {
        CmaEs::with_covariance(mean, sigma, lambda, seed, false)
    }

    /// Like [`CmaEs::new`], with a diagonal covariance when `separable` (sep-CMA-ES).
    pub fn with_covariance(
        mean: Vec<f64>,
        sigma: f64,
        lambda: usize,
        seed: u64,
        separable: bool,
    ) -> anyhow::Result<CmaEs> {
        let n = mean.len();
        ensure!(n >= 1, "CMA-ES needs at least one dimension");
        ensure!(lambda >= 2, "CMA-ES needs a population of at least 2");
        ensure!(
            sigma.is_finite() && sigma > 0.0,
            "CMA-ES step size must be positive, got {sigma}"
        );
        let (c, b) = if separable {
            (vec![1.0; n], Vec::new())
        } else {
            let mut identity = vec![0.0; n * n];
            for i in 0..n {
                identity[i * n + i] = 1.0;
            }
            (identity.clone(), identity)
        };
        Ok(CmaEs {
            p: Params::new(n, lambda, separable),
            mean,
            sigma,
            c,
            b,
            d: vec![1.0; n],
            pc: vec![0.0; n],
            ps: vec![0.0; n],
            generation: 0,
            evaluations: 0,
            eigen_generation: 0,
            rng: ChaCha8Rng::seed_from_u64(seed),
            asked: Vec::new(),
        })
    }

    /// Dimension of the search space.
    pub fn dim(&self) -> usize {
        self.p.n
    }

    /// Samples per generation.
    pub fn population(&self) -> usize {
        self.p.lambda
    }

    /// The distribution's mean (the current best estimate).
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// The current step size σ.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// Generations told so far.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Fitness values told so far.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// The condition number of `C` (ratio of its largest to smallest eigenvalue).
    pub fn condition(&self) -> f64 {
        let max = self.d.iter().cloned().fold(0.0, f64::max);
        let min = self.d.iter().cloned().fold(f64::INFINITY, f64::min);
        (max / min).powi(2)
    }

    /// Samples a new population of [`CmaEs::population`] candidates.
    ///
    /// Calling `ask` again before `tell` discards the previous samples.
    pub fn ask(&mut self) -> Vec<Vec<f64>> {
        let n = self.p.n;
        self.asked.clear();
        let mut xs = Vec::with_capacity(self.p.lambda);
        for _ in 0..self.p.lambda {
            let dz: Vec<f64> = (0..n)
                .map(|i| self.d[i] * self.rng.sample::<f64, _>(StandardNormal))
                .collect();
            let y: Vec<f64> = if self.p.separable {
                dz
            } else {
                (0..n)
                    .map(|i| {
                        let row = &self.b[i * n..(i + 1) * n];
                        row.iter().zip(&dz).map(|(b, v)| b * v).sum()
                    })
                    .collect()
            };
            xs.push(
                self.mean
                    .iter()
                    .zip(&y)
                    .map(|(m, y)| m + self.sigma * y)
                    .collect(),
            );
            self.asked.push(y);
        }
        xs
    }

    /// Updates the distribution from the fitness (lower is better) of the candidates the last
    /// [`CmaEs::ask`] returned, in the same order.
    pub fn tell(&mut self, fitness: &[f64]) -> anyhow::Result<Generation> {
        let (n, lambda, mu) = (self.p.n, self.p.lambda, self.p.mu);
        ensure!(
            self.asked.len() == lambda,
            "CMA-ES: tell without a matching ask"
        );
        ensure!(
            fitness.len() == lambda,
            "CMA-ES: {} fitness values for a population of {lambda}",
            fitness.len()
        );
        ensure!(
            fitness.iter().all(|f| !f.is_nan()),
            "CMA-ES: a fitness value is NaN"
        );
        let mut order: Vec<usize> = (0..lambda).collect();
        order.sort_by(|&a, &b| fitness[a].total_cmp(&fitness[b]).then(a.cmp(&b)));
        let w = &self.p.weights;

        // Mean: m += σ · y_w.
        let mut yw = vec![0.0; n];
        for (k, &idx) in order[..mu].iter().enumerate() {
            for (acc, y) in yw.iter_mut().zip(&self.asked[idx]) {
                *acc += w[k] * y;
            }
        }
        for (m, y) in self.mean.iter_mut().zip(&yw) {
            *m += self.sigma * y;
        }

        // Step-size path: ps = (1 − cs) ps + √(cs (2 − cs) μeff) · C^{-1/2} y_w.
        let (cs, c1, cmu) = (self.p.cs, self.p.c1, self.p.cmu);
        let inv_sqrt_c_yw = self.inv_sqrt_c_times(&yw);
        let ks = (cs * (2.0 - cs) * self.p.mu_eff).sqrt();
        for (p, v) in self.ps.iter_mut().zip(&inv_sqrt_c_yw) {
            *p = (1.0 - cs) * *p + ks * v;
        }
        let ps_norm = norm(&self.ps);
        let g = (self.generation + 1) as f64;
        let hsig = ps_norm / (1.0 - (1.0 - cs).powf(2.0 * g)).sqrt() / self.p.chi_n
            < 1.4 + 2.0 / (n as f64 + 1.0);
        let hsig = if hsig { 1.0 } else { 0.0 };

        self.update_covariance(&order, &yw, hsig);

        // Step size.
        self.sigma *= ((cs / self.p.damps) * (ps_norm / self.p.chi_n - 1.0)).exp();

        self.generation += 1;
        self.evaluations += lambda as u64;
        self.asked.clear();
        let lazy_gap = lambda as f64 / (c1 + cmu) / n as f64 / 10.0;
        if self.p.separable {
            ensure!(
                self.c.iter().all(|v| v.is_finite()),
                "CMA-ES: the covariance is no longer finite"
            );
            self.d = self
                .c
                .iter()
                .map(|v| v.max(f64::MIN_POSITIVE).sqrt())
                .collect();
            self.eigen_generation = self.generation;
        } else if (self.generation - self.eigen_generation) as f64 > lazy_gap {
            self.update_eigen()?;
        }
        let best = fitness[order[0]];
        let mean = fitness.iter().sum::<f64>() / lambda as f64;
        Ok(Generation {
            generation: self.generation,
            best,
            mean,
            sigma: self.sigma,
        })
    }

    /// The covariance path, `pc = (1 − cc) pc + hsig · √(cc (2 − cc) μeff) · y_w`, and the
    /// covariance: its rank-one update from `pc` and rank-μ update from the best `μ` steps of the
    /// last [`CmaEs::ask`] (`order`: the candidates from best to worst); only the diagonal when
    /// separable.
    fn update_covariance(&mut self, order: &[usize], yw: &[f64], hsig: f64) {
        let (n, mu) = (self.p.n, self.p.mu);
        let (cc, c1, cmu) = (self.p.cc, self.p.c1, self.p.cmu);
        let w = &self.p.weights;
        let kc = (cc * (2.0 - cc) * self.p.mu_eff).sqrt();
        for (p, y) in self.pc.iter_mut().zip(yw) {
            *p = (1.0 - cc) * *p + hsig * kc * y;
        }
        let keep = 1.0 - c1 - cmu + (1.0 - hsig) * c1 * cc * (2.0 - cc);
        if self.p.separable {
            for i in 0..n {
                let rank_mu: f64 = order[..mu]
                    .iter()
                    .enumerate()
                    .map(|(k, &idx)| w[k] * self.asked[idx][i] * self.asked[idx][i])
                    .sum();
                self.c[i] = keep * self.c[i] + c1 * self.pc[i] * self.pc[i] + cmu * rank_mu;
            }
        }
        for i in (0..n).filter(|_| !self.p.separable) {
            for j in 0..=i {
                let mut rank_mu = 0.0;
                for (k, &idx) in order[..mu].iter().enumerate() {
                    let y = &self.asked[idx];
                    rank_mu += w[k] * y[i] * y[j];
                }
                let v = keep * self.c[i * n + j] + c1 * self.pc[i] * self.pc[j] + cmu * rank_mu;
                self.c[i * n + j] = v;
                self.c[j * n + i] = v;
            }
        }
    }

    /// `C^{-1/2} v = B D⁻¹ Bᵀ v`.
    fn inv_sqrt_c_times(&self, v: &[f64]) -> Vec<f64> {
        let n = self.p.n;
        if self.p.separable {
            return v.iter().zip(&self.d).map(|(x, d)| x / d).collect();
        }
        let mut bt_v = vec![0.0; n];
        for (row, vi) in self.b.chunks_exact(n).zip(v) {
            for (acc, b) in bt_v.iter_mut().zip(row) {
                *acc += b * vi;
            }
        }
        for (x, d) in bt_v.iter_mut().zip(&self.d) {
            *x /= d;
        }
        (0..n)
            .map(|i| {
                let row = &self.b[i * n..(i + 1) * n];
                row.iter().zip(&bt_v).map(|(b, x)| b * x).sum()
            })
            .collect()
    }

    fn update_eigen(&mut self) -> anyhow::Result<()> {
        let n = self.p.n;
        let (values, vectors) = symmetric_eigen(&self.c, n);
        ensure!(
            values.iter().all(|v| v.is_finite()),
            "CMA-ES: the covariance matrix is no longer finite"
        );
        // Tiny negative eigenvalues are round-off; floor them so D stays real and invertible.
        let max = values
            .iter()
            .cloned()
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        self.d = values.iter().map(|&v| v.max(max * 1e-20).sqrt()).collect();
        self.b = vectors;
        self.eigen_generation = self.generation;
        Ok(())
    }

    /// Writes the whole state into `dir` (`cmaes.json` and `cmaes.safetensors`).
    pub fn save(&self, dir: &Path) -> anyhow::Result<()> {
        let scalars = Scalars {
            params: self.p.clone(),
            sigma: self.sigma,
            generation: self.generation,
            evaluations: self.evaluations,
            eigen_generation: self.eigen_generation,
            rng: self.rng.clone(),
            asked: self.asked.len(),
        };
        std::fs::write(dir.join("cmaes.json"), serde_json::to_vec_pretty(&scalars)?)?;
        let mut arrays = Tensors::<f64>::new();
        for (name, v) in [
            ("mean", &self.mean),
            ("c", &self.c),
            ("b", &self.b),
            ("d", &self.d),
            ("pc", &self.pc),
            ("ps", &self.ps),
        ] {
            arrays.insert(name, &[v.len()], v.clone());
        }
        arrays.insert("asked", &[self.asked.len(), self.p.n], self.asked.concat());
        arrays.save(dir.join("cmaes.safetensors"))
    }

    /// Restores what [`CmaEs::save`] wrote.
    pub fn load(dir: &Path) -> anyhow::Result<CmaEs> {
        let path = dir.join("cmaes.json");
        let s: Scalars = serde_json::from_slice(
            &std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?,
        )
        .with_context(|| format!("{} is damaged", path.display()))?;
        let n = s.params.n;
        let path = dir.join("cmaes.safetensors");
        let mut arrays = Tensors::<f64>::load(&path)?;
        let (c_len, b_len) = if s.params.separable {
            (n, 0)
        } else {
            (n * n, n * n)
        };
        let mut take = |name: &str, shape: &[usize]| {
            arrays
                .take(name, shape)
                .with_context(|| format!("{} does not match cmaes.json", path.display()))
        };
        let asked = take("asked", &[s.asked, n])?;
        Ok(CmaEs {
            mean: take("mean", &[n])?,
            c: take("c", &[c_len])?,
            b: take("b", &[b_len])?,
            d: take("d", &[n])?,
            pc: take("pc", &[n])?,
            ps: take("ps", &[n])?,
            sigma: s.sigma,
            generation: s.generation,
            evaluations: s.evaluations,
            eigen_generation: s.eigen_generation,
            asked: asked.chunks(n.max(1)).map(<[f64]>::to_vec).collect(),
            rng: s.rng,
            p: s.params,
        })
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(x: &[f64]) -> f64 {
        x.iter().map(|v| v * v).sum()
    }

    fn rosenbrock(x: &[f64]) -> f64 {
        x.windows(2)
            .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
            .sum()
    }

    /// Runs until the best fitness is below `target` or `max_evals` are spent; returns
    /// (best fitness, evaluations, the optimiser).
    fn minimise(
        f: fn(&[f64]) -> f64,
        x0: Vec<f64>,
        sigma: f64,
        target: f64,
        max_evals: u64,
    ) -> (f64, u64, CmaEs) {
        minimise_with(f, x0, sigma, target, max_evals, false)
    }

    fn minimise_with(
        f: fn(&[f64]) -> f64,
        x0: Vec<f64>,
        sigma: f64,
        target: f64,
        max_evals: u64,
        separable: bool,
    ) -> (f64, u64, CmaEs) {
        let lambda = default_population(x0.len());
        let mut es = CmaEs::with_covariance(x0, sigma, lambda, 7, separable).unwrap();
        let mut best = f64::INFINITY;
        while es.evaluations() < max_evals && best > target {
            let xs = es.ask();
            let fit: Vec<f64> = xs.iter().map(|x| f(x)).collect();
            let g = es.tell(&fit).unwrap();
            best = best.min(g.best);
        }
        (best, es.evaluations(), es)
    }

    #[test]
    fn solves_the_10d_sphere() {
        let (best, evals, es) = minimise(sphere, vec![3.0; 10], 1.0, 1e-8, 3_000);
        eprintln!(
            "sphere: {best:e} after {evals} evaluations, σ = {:e}",
            es.sigma()
        );
        assert!(
            best <= 1e-8,
            "sphere reached only {best:e} in {evals} evaluations"
        );
        assert!(sphere(es.mean()) < 1e-6, "the mean is far from the optimum");
    }

    /// An axis-aligned ellipsoid with condition 10⁶: what a diagonal covariance can learn.
    fn ellipsoid(x: &[f64]) -> f64 {
        let n = x.len() as f64;
        x.iter()
            .enumerate()
            .map(|(i, v)| 10f64.powf(6.0 * i as f64 / (n - 1.0)) * v * v)
            .sum()
    }

    #[test]
    fn separable_cma_es_solves_the_sphere_and_an_axis_aligned_ellipsoid() {
        let (best, evals, _) = minimise_with(sphere, vec![3.0; 10], 1.0, 1e-8, 3_000, true);
        assert!(
            best <= 1e-8,
            "sphere reached only {best:e} in {evals} evaluations"
        );
        let (best, evals, es) = minimise_with(ellipsoid, vec![1.0; 20], 0.5, 1e-8, 40_000, true);
        assert!(
            best <= 1e-8,
            "ellipsoid reached only {best:e} in {evals} evaluations"
        );
        // The diagonal learned the scales: condition of C near the ellipsoid's 10⁶.
        assert!(es.condition() > 1e4, "condition {:e}", es.condition());
        // The full covariance is not stored.
        assert_eq!(es.c.len(), 20);
        assert!(es.b.is_empty());
    }

    #[test]
    fn separable_resume_is_exact() {
        let dir = std::env::temp_dir().join(format!("rlrt-wm-sepcma-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut a = CmaEs::with_covariance(vec![1.0; 6], 0.3, 8, 3, true).unwrap();
        for _ in 0..10 {
            let xs = a.ask();
            let fit: Vec<f64> = xs.iter().map(|x| ellipsoid(x)).collect();
            a.tell(&fit).unwrap();
        }
        a.save(&dir).unwrap();
        let mut b = CmaEs::load(&dir).unwrap();
        for _ in 0..5 {
            let (xa, xb) = (a.ask(), b.ask());
            assert_eq!(xa, xb);
            let fit: Vec<f64> = xa.iter().map(|x| ellipsoid(x)).collect();
            assert_eq!(a.tell(&fit).unwrap(), b.tell(&fit).unwrap());
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn solves_the_10d_rosenbrock() {
        let (best, evals, es) = minimise(rosenbrock, vec![0.0; 10], 0.5, 1e-8, 15_000);
        eprintln!(
            "rosenbrock: {best:e} after {evals} evaluations, condition {:e}",
            es.condition()
        );
        assert!(
            best <= 1e-8,
            "Rosenbrock reached only {best:e} in {evals} evaluations"
        );
        for v in es.mean() {
            assert!(
                (v - 1.0).abs() < 1e-3,
                "mean {:?} is not at (1, …, 1)",
                es.mean()
            );
        }
    }

    #[test]
    fn same_seed_same_samples_and_resume_is_exact() {
        let dir = std::env::temp_dir().join(format!("rlrt-wm-cma-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut a = CmaEs::new(vec![1.0; 5], 0.3, 8, 3).unwrap();
        let mut b = CmaEs::new(vec![1.0; 5], 0.3, 8, 3).unwrap();
        for _ in 0..20 {
            let xa = a.ask();
            assert_eq!(xa, b.ask());
            let fit: Vec<f64> = xa.iter().map(|x| rosenbrock(x)).collect();
            a.tell(&fit).unwrap();
            b.tell(&fit).unwrap();
        }
        a.save(&dir).unwrap();
        let mut c = CmaEs::load(&dir).unwrap();
        // Saved between ask and tell: the restored optimiser takes the pending fitness.
        let xa = a.ask();
        a.save(&dir).unwrap();
        let mut d = CmaEs::load(&dir).unwrap();
        let fit: Vec<f64> = xa.iter().map(|x| rosenbrock(x)).collect();
        assert_eq!(a.tell(&fit).unwrap(), d.tell(&fit).unwrap());
        c.ask();
        c.tell(&fit).unwrap();
        for _ in 0..20 {
            let xa = a.ask();
            assert_eq!(xa, c.ask(), "the restored optimiser diverged");
            assert_eq!(
                xa,
                d.ask(),
                "the optimiser restored mid-generation diverged"
            );
            let fit: Vec<f64> = xa.iter().map(|x| rosenbrock(x)).collect();
            let g = a.tell(&fit).unwrap();
            assert_eq!(g, c.tell(&fit).unwrap());
            assert_eq!(g, d.tell(&fit).unwrap());
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn rejects_bad_input() {
        assert!(CmaEs::new(vec![], 0.1, 8, 0).is_err());
        assert!(CmaEs::new(vec![0.0], 0.0, 8, 0).is_err());
        assert!(CmaEs::new(vec![0.0], 0.1, 1, 0).is_err());
        let mut es = CmaEs::new(vec![0.0; 3], 0.1, 4, 0).unwrap();
        assert!(es.tell(&[0.0; 4]).is_err(), "tell before ask");
        es.ask();
        assert!(es.tell(&[0.0; 3]).is_err(), "wrong count");
        assert!(es.tell(&[0.0, f64::NAN, 0.0, 0.0]).is_err(), "NaN");
    }
}

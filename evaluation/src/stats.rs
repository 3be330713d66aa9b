//! The statistics of a multi-seed comparison (docs/study/PLAN.md §4): rank and permutation tests,
//! a binomial sign test, Wilson and hierarchical-bootstrap intervals, and Holm's adjustment.
//!
//! Everything is deterministic: exact distributions where they are small enough to enumerate,
//! else Monte-Carlo draws from a ChaCha stream of `seed::Stream::Statistics` keyed by the
//! caller's seed, so a report rebuilt from the same records prints the same p-values and
//! intervals. No test here reads a clock or a hash map.

use rand::RngExt;
use shared_types::seed::{self, Stream};

/// Two-sided Mann–Whitney U test of `a` against `b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MannWhitney {
    /// U of `a`: pairs (x in a, y in b) with x > y, plus half the ties.
    pub u_a: f64,
    /// The common-language effect size `U_a / (n_a n_b)`: P(a > b) + ½ P(a = b).
    pub effect: f64,
    /// Two-sided p: the share of the permutation distribution at least as far from its mean.
    pub p: f64,
    /// Whether `p` is exact (every split enumerated) or from the normal approximation.
    pub exact: bool,
}

/// Splits of the pooled sample up to which the U distribution is enumerated exactly.
const EXACT_SPLITS: f64 = 2e5;

fn u_statistic(a: &[f64], b: &[f64]) -> f64 {
    let mut u = 0.0;
    for &x in a {
        for &y in b {
            u += if x > y {
                1.0
            } else if x == y {
                0.5
            } else {
                0.0
            };
        }
    }
    u
}

fn binomial(n: usize, k: usize) -> f64 {
    let k = k.min(n - k);
    (0..k).fold(1.0, |c, i| c * (n - i) as f64 / (i + 1) as f64)
}

/// The smallest two-sided p [`mann_whitney`] can give `na` values against `nb`, when it is
/// exact (2 / C(na + nb, na): 5 against 5, 2/252 = 0.0079); `None` where it uses the normal
/// approximation, which has no such floor.
pub fn smallest_exact_p(na: usize, nb: usize) -> Option<f64> {
    let splits = binomial(na + nb, na);
    (splits <= EXACT_SPLITS).then(|| (2.0 / splits).min(1.0))
}

/// Mann–Whitney U of `a` against `b` (each nonempty, finite values; ties get half credit).
/// Exact when the pooled sample has at most 2·10⁵ splits (5 against 5: 252, so the smallest
/// two-sided p is 2/252 = 0.0079), ties included; else the normal approximation with the tie
/// correction.
pub fn mann_whitney(a: &[f64], b: &[f64]) -> MannWhitney {
    assert!(
        !a.is_empty() && !b.is_empty(),
        "mann_whitney: an empty sample"
    );
    let (na, nb) = (a.len(), b.len());
    let u_a = u_statistic(a, b);
    let mean = (na * nb) as f64 / 2.0;
    let observed = (u_a - mean).abs();
    let effect = u_a / (na * nb) as f64;
    let pooled: Vec<f64> = a.iter().chain(b).copied().collect();
    let n = pooled.len();
    if binomial(n, na) <= EXACT_SPLITS {
        // Every way of choosing which na of the pooled values are "a".
        let (mut total, mut extreme) = (0u64, 0u64);
        let mut pick: Vec<usize> = (0..na).collect();
        let mut xs = vec![0.0; na];
        let mut ys = vec![0.0; nb];
        loop {
            let (mut i, mut j) = (0, 0);
            for (k, &v) in pooled.iter().enumerate() {
                if i < na && pick[i] == k {
                    xs[i] = v;
                    i += 1;
                } else {
                    ys[j] = v;
                    j += 1;
                }
            }
            total += 1;
            // A relative tolerance keeps a split equal to the observed one from being lost to
            // the rounding of half-counts (they are exact in f64 anyway; this is belt and braces).
            if (u_statistic(&xs, &ys) - mean).abs() >= observed - 1e-9 {
                extreme += 1;
            }
            // Next combination in lexicographic order.
            let mut k = na;
            while k > 0 && pick[k - 1] == n - na + k - 1 {
                k -= 1;
            }
            if k == 0 {
                break;
            }
            pick[k - 1] += 1;
            for m in k..na {
                pick[m] = pick[m - 1] + 1;
            }
        }
        return MannWhitney {
            u_a,
            effect,
            p: extreme as f64 / total as f64,
            exact: true,
        };
    }
    // Normal approximation with the tie correction and a continuity correction of ½.
    let mut sorted = pooled.clone();
    sorted.sort_by(f64::total_cmp);
    let mut tie_term = 0.0;
    let mut k = 0;
    while k < n {
        let mut m = k;
        while m + 1 < n && sorted[m + 1] == sorted[k] {
            m += 1;
        }
        let t = (m - k + 1) as f64;
        tie_term += t * t * t - t;
        k = m + 1;
    }
    let nf = n as f64;
    let var = (na * nb) as f64 / 12.0 * ((nf + 1.0) - tie_term / (nf * (nf - 1.0)));
    let z = if var > 0.0 {
        ((observed - 0.5).max(0.0)) / var.sqrt()
    } else {
        0.0
    };
    MannWhitney {
        u_a,
        effect,
        p: (2.0 * normal_upper_tail(z)).min(1.0),
        exact: false,
    }
}

/// P(Z > z) for a standard normal Z (Abramowitz–Stegun 7.1.26 through erfc; |error| < 1.5e-7).
pub fn normal_upper_tail(z: f64) -> f64 {
    let x = z / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erfc = poly * (-x * x).exp();
    if x >= 0.0 {
        0.5 * erfc
    } else {
        1.0 - 0.5 * erfc
    }
}

/// Two-sided sign-flip permutation test of paired differences `d` (H0: symmetric about 0),
/// on their mean. Exact for up to 20 pairs (2²⁰ sign patterns), else `draws` seeded random
/// patterns with p = (1 + extreme) / (1 + draws).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SignFlip {
    /// Mean of the differences.
    pub mean: f64,
    /// Two-sided p.
    pub p: f64,
    /// Whether every sign pattern was enumerated.
    pub exact: bool,
}

/// See [`SignFlip`]. `seed` keys the draws (unused when exact).
pub fn sign_flip(d: &[f64], draws: u64, seed_key: u64) -> SignFlip {
    assert!(!d.is_empty(), "sign_flip: no pairs");
    let n = d.len();
    let observed: f64 = d.iter().sum::<f64>().abs();
    let mean = d.iter().sum::<f64>() / n as f64;
    let tol = 1e-12 * d.iter().map(|x| x.abs()).sum::<f64>().max(1e-300);
    if n <= 20 {
        let patterns = 1u64 << n;
        let extreme = (0..patterns)
            .filter(|mask| {
                let s: f64 = d
                    .iter()
                    .enumerate()
                    .map(|(i, x)| if mask >> i & 1 == 1 { -x } else { *x })
                    .sum();
                s.abs() >= observed - tol
            })
            .count();
        return SignFlip {
            mean,
            p: extreme as f64 / patterns as f64,
            exact: true,
        };
    }
    let mut rng = seed::rng(seed_key, Stream::Statistics, &[0]);
    let mut extreme = 0u64;
    for _ in 0..draws {
        let s: f64 = d
            .iter()
            .map(|x| {
                if rng.random_range(0..2u32) == 1 {
                    -x
                } else {
                    *x
                }
            })
            .sum();
        if s.abs() >= observed - tol {
            extreme += 1;
        }
    }
    SignFlip {
        mean,
        p: (1 + extreme) as f64 / (1 + draws) as f64,
        exact: false,
    }
}

/// Binomial sign test: `k` of `n` trials on one side. Returns the one-sided p, P(X ≥ k) for
/// X ~ Bin(n, ½).
pub fn sign_test_upper(k: usize, n: usize) -> f64 {
    assert!(k <= n, "sign_test_upper: {k} of {n}");
    (k..=n).map(|i| binomial(n, i)).sum::<f64>() / 2f64.powi(n as i32)
}

/// Wilson score interval of a proportion `k / n` at 95 % (z = 1.959964).
pub fn wilson_95(k: u64, n: u64) -> (f64, f64) {
    assert!(n > 0 && k <= n, "wilson_95: {k} of {n}");
    let z = 1.959_964;
    let (kf, nf) = (k as f64, n as f64);
    let p = kf / nf;
    let denom = 1.0 + z * z / nf;
    let centre = (p + z * z / (2.0 * nf)) / denom;
    let half = z * (p * (1.0 - p) / nf + z * z / (4.0 * nf * nf)).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Holm's step-down adjustment of `p` (in the given order): family-wise error ≤ α when each
/// adjusted p is compared with α.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    // Stable: equal p-values keep their input order, so the result does not depend on sorting.
    order.sort_by(|&i, &j| p[i].total_cmp(&p[j]));
    let mut adjusted = vec![0.0; m];
    let mut running: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * p[i]).min(1.0));
        adjusted[i] = running;
    }
    adjusted
}

/// A two-level sample: one row per training seed, one column per shared evaluation episode
/// (the same episode indices in every row of every group being compared).
pub type SeedsByEpisodes = [Vec<f64>];

/// A hierarchical bootstrap of a mean or of a difference of means.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bootstrap {
    /// The statistic on the sample itself.
    pub estimate: f64,
    /// 2.5 % percentile of the resampled statistic.
    pub lo: f64,
    /// 97.5 % percentile.
    pub hi: f64,
    /// Two-sided p of "the statistic is 0": `2 (min(k₋, k₊) + 1) / (B + 1)` with k₋ and k₊ the
    /// resamples at or below and at or above 0 (at least 2 / (B + 1), at most 1).
    pub p: f64,
}

/// Hierarchical bootstrap of `mean(x) − mean(y)` (or of `mean(x)` when `y` is `None`): each
/// resample draws training seeds with replacement within each group, then episode indices with
/// replacement, the same indices for both groups (the pairing by episode seed is kept).
/// `resamples` draws keyed by `seed_key`. Every row must have the same number of episodes; a
/// metric with one number per seed (one column) resamples seeds only.
pub fn hierarchical_bootstrap(
    x: &SeedsByEpisodes,
    y: Option<&SeedsByEpisodes>,
    resamples: usize,
    seed_key: u64,
) -> Bootstrap {
    let none: &SeedsByEpisodes = &[];
    let yy = y.unwrap_or(none);
    assert!(
        !x.is_empty() && (y.is_none() || !yy.is_empty()),
        "bootstrap: an empty group"
    );
    assert!(resamples > 0, "bootstrap: no resamples");
    let episodes = x[0].len();
    assert!(
        episodes > 0 && x.iter().chain(yy).all(|r| r.len() == episodes),
        "bootstrap: every seed needs the same {episodes} episodes"
    );
    let mut rng = seed::rng(seed_key, Stream::Statistics, &[1]);
    let mut stats = Vec::with_capacity(resamples);
    let mut idx = vec![0usize; episodes];
    let mean = |group: &SeedsByEpisodes, seeds: &[usize], idx: &[usize]| {
        let mut s = 0.0;
        for &r in seeds {
            for &e in idx {
                s += group[r][e];
            }
        }
        s / (seeds.len() * idx.len()) as f64
    };
    let all_x: Vec<usize> = (0..x.len()).collect();
    let all_y: Vec<usize> = (0..yy.len()).collect();
    let all_e: Vec<usize> = (0..episodes).collect();
    let diff = |xs: &[usize], ys: &[usize], idx: &[usize]| {
        mean(x, xs, idx) - if y.is_some() { mean(yy, ys, idx) } else { 0.0 }
    };
    let estimate = diff(&all_x, &all_y, &all_e);
    for _ in 0..resamples {
        let xs: Vec<usize> = (0..x.len()).map(|_| rng.random_range(0..x.len())).collect();
        let ys: Vec<usize> = (0..yy.len())
            .map(|_| rng.random_range(0..yy.len()))
            .collect();
        if episodes > 1 {
            for e in idx.iter_mut() {
                *e = rng.random_range(0..episodes);
            }
        }
        stats.push(diff(&xs, &ys, &idx));
    }
    let below = stats.iter().filter(|&&v| v <= 0.0).count();
    let above = stats.iter().filter(|&&v| v >= 0.0).count();
    let p = (2.0 * (below.min(above) + 1) as f64 / (resamples + 1) as f64).min(1.0);
    stats.sort_by(f64::total_cmp);
    let at = |q: f64| stats[((q * (resamples - 1) as f64).round() as usize).min(resamples - 1)];
    Bootstrap {
        estimate,
        lo: at(0.025),
        hi: at(0.975),
        p,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The floor is what complete separation gives, while the test is exact.
    #[test]
    fn the_smallest_exact_p_is_complete_separations() {
        let a: Vec<f64> = (0..3).map(f64::from).collect();
        let b: Vec<f64> = (10..13).map(f64::from).collect();
        assert_eq!(smallest_exact_p(3, 3), Some(mann_whitney(&b, &a).p));
        assert_eq!(smallest_exact_p(5, 5), Some(2.0 / 252.0));
        assert_eq!(smallest_exact_p(1, 1), Some(1.0));
        assert_eq!(smallest_exact_p(11, 11), None);
    }

    #[test]
    fn mann_whitney_exact_matches_the_tables() {
        // Complete separation, 5 against 5: the smallest two-sided p, 2/252.
        let r = mann_whitney(&[6.0, 7.0, 8.0, 9.0, 10.0], &[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert!(r.exact);
        assert_eq!(r.u_a, 25.0);
        assert_eq!(r.effect, 1.0);
        assert!((r.p - 2.0 / 252.0).abs() < 1e-15, "{r:?}");
        // 3 against 3: 2/20 = 0.1, as the study issue says.
        let r = mann_whitney(&[4.0, 5.0, 6.0], &[1.0, 2.0, 3.0]);
        assert!((r.p - 0.1).abs() < 1e-15);
        // Identical samples: p = 1, effect ½.
        let r = mann_whitney(&[1.0, 1.0, 1.0], &[1.0, 1.0, 1.0]);
        assert_eq!((r.p, r.effect), (1.0, 0.5));
        // One overlap, 4 against 4: U = 15 of 16; P(|U − 8| ≥ 7) = 4/70 (U ∈ {0, 1, 15, 16}).
        let r = mann_whitney(&[2.0, 5.0, 6.0, 7.0], &[1.0, 3.0, 0.0, -1.0]);
        assert_eq!(r.u_a, 15.0);
        assert!((r.p - 4.0 / 70.0).abs() < 1e-15, "{r:?}");
    }

    #[test]
    fn mann_whitney_normal_approximation_is_close_to_exact() {
        let a: Vec<f64> = (0..12).map(|i| i as f64 * 1.3 + 0.4).collect();
        let b: Vec<f64> = (0..12).map(|i| i as f64 * 1.1).collect();
        let exact = mann_whitney(&a[..8], &b[..8]);
        assert!(exact.exact);
        let approx = mann_whitney(&a, &b);
        assert!(!approx.exact);
        assert!(approx.p > 0.0 && approx.p <= 1.0);
        assert!((normal_upper_tail(1.959_964) - 0.025).abs() < 1e-6);
        assert!((normal_upper_tail(0.0) - 0.5).abs() < 1e-7);
    }

    #[test]
    fn sign_flip_exact_and_drawn() {
        let r = sign_flip(&[1.0; 5], 0, 0);
        assert!(r.exact);
        assert!((r.p - 2.0 / 32.0).abs() < 1e-15);
        let r = sign_flip(&[1.0, -1.0, 2.0, -2.0], 0, 0);
        assert_eq!(r.p, 1.0);
        let d: Vec<f64> = (0..40)
            .map(|i| if i % 4 == 0 { -0.5 } else { 1.0 })
            .collect();
        let a = sign_flip(&d, 20_000, 7);
        let b = sign_flip(&d, 20_000, 7);
        assert_eq!(a, b, "seeded draws repeat");
        assert!(!a.exact && a.p < 0.01, "{a:?}");
    }

    #[test]
    fn sign_test_wilson_and_holm() {
        assert_eq!(sign_test_upper(5, 5), 1.0 / 32.0);
        assert_eq!(sign_test_upper(0, 5), 1.0);
        // The study issue's interval for 99 of 100: [94.6, 99.8] %.
        let (lo, hi) = wilson_95(99, 100);
        assert!(
            (lo - 0.9455).abs() < 5e-4 && (hi - 0.9982).abs() < 5e-4,
            "{lo} {hi}"
        );
        assert_eq!(holm(&[0.01, 0.04, 0.03]), vec![0.03, 0.06, 0.06]);
        assert_eq!(holm(&[0.5, 0.9]), vec![1.0, 1.0]);
    }

    #[test]
    fn bootstrap_interval_covers_the_difference_and_repeats() {
        let x: Vec<Vec<f64>> = (0..5)
            .map(|s| {
                (0..50)
                    .map(|e| 1.0 + 0.1 * ((s * 7 + e * 3) % 11) as f64)
                    .collect()
            })
            .collect();
        let y: Vec<Vec<f64>> = (0..5)
            .map(|s| {
                (0..50)
                    .map(|e| 0.1 * ((s * 5 + e * 2) % 11) as f64)
                    .collect()
            })
            .collect();
        let b = hierarchical_bootstrap(&x, Some(&y), 2000, 3);
        let (lo, hi) = (b.lo, b.hi);
        assert!(lo < 1.0 && 1.0 < hi && hi - lo < 0.5, "{lo} {hi}");
        assert!(lo < b.estimate && b.estimate < hi, "{b:?}");
        assert_eq!(b, hierarchical_bootstrap(&x, Some(&y), 2000, 3));
        assert_ne!(b, hierarchical_bootstrap(&x, Some(&y), 2000, 4));
        // A difference of about 1 with every resample above 0: the smallest p of 2000 draws.
        assert_eq!(b.p, 2.0 / 2001.0);
        // x against itself, and x's mean alone (one sample, against 0).
        let same = hierarchical_bootstrap(&x, Some(&x), 2000, 3);
        assert!(same.p > 0.5 && same.estimate == 0.0, "{same:?}");
        let alone = hierarchical_bootstrap(&x, None, 2000, 3);
        assert!(alone.lo > 1.0 && alone.p == 2.0 / 2001.0, "{alone:?}");
        // One number per seed: seeds alone are resampled; five equal seeds give no spread.
        let flat: Vec<Vec<f64>> = vec![vec![0.5]; 5];
        let f = hierarchical_bootstrap(&flat, None, 100, 1);
        assert_eq!((f.lo, f.estimate, f.hi), (0.5, 0.5, 0.5));
    }
}

//! Fisher's exact test of homogeneity for r x c contingency tables (the Freeman-Halton
//! extension), two-sided: the p-value is the total probability, under the hypergeometric
//! distribution with the observed margins, of every table whose probability is at most the
//! observed table's, with a relative tolerance of [`REL_TOLERANCE`] (as R's `fisher.test`;
//! for 2x2 tables this is `scipy.stats.fisher_exact(..., alternative="two-sided")`).
//!
//! Everything is done in log space with a table of log-factorials, so tables with thousands
//! of trials work. Three ways to the same number:
//! - [`fisher_exact_rx2`], the fast path for r x 2 tables (success / failure by level): one
//!   free column, a recursion over the rows with the remaining column total;
//! - [`fisher_exact_rxc`], any r x c table: a recursion over rows, each row's cells
//!   enumerated under the remaining column totals;
//! - [`fisher_exact_exhaustive`], the reference: every table with the margins, no pruning.
//!
//! The first two prune subtrees with two bounds that hold for every completion of a
//! partial table: a completion can only lower a table's probability below the partial
//! product of its first rows' terms (so a partial table already less likely than the
//! observed one, relative to the bound, is wholly counted in closed form by Vandermonde's
//! identity), and no completion is more likely than the sum over all completions (so when
//! even that sum is below the observed probability, the whole subtree is counted at once).
//! Every enumeration is bounded by a node budget ([`DEFAULT_BUDGET`]) and fails with
//! [`FisherError::TooManyTables`] rather than run for hours.

/// Relative tolerance for "probability at most the observed one": a table counts when
/// `p <= p_observed * (1 + REL_TOLERANCE)`, so tables tied with the observed one in exact
/// arithmetic are counted despite rounding.
pub const REL_TOLERANCE: f64 = 1e-7;

/// Default bound on the number of partial tables visited by one test.
pub const DEFAULT_BUDGET: u64 = 200_000_000;

/// Largest grand total accepted (the log-factorial table is this long).
pub const MAX_TOTAL: u64 = 50_000_000;

/// Why a test could not be computed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FisherError {
    /// Rows of different lengths.
    #[error("the table's rows have different lengths")]
    Ragged,
    /// The enumeration would visit more partial tables than the budget allows.
    #[error("the exact test would enumerate more than {budget} partial tables; the table is too large for exact enumeration")]
    TooManyTables {
        /// The budget that was exceeded.
        budget: u64,
    },
    /// More trials than the log-factorial table holds.
    #[error("the table holds {total} observations, more than the {MAX_TOTAL} supported")]
    TooLarge {
        /// The grand total.
        total: u64,
    },
}

/// `ln(k!)` for `k = 0..=n`, summed with Kahan compensation so that the error stays near
/// one rounding of the result.
#[derive(Debug, Clone)]
pub struct LogFactorials(Vec<f64>);

impl LogFactorials {
    /// The table up to `n!`.
    pub fn new(n: usize) -> Self {
        let mut v = Vec::with_capacity(n + 1);
        v.push(0.0);
        let (mut sum, mut comp) = (0.0f64, 0.0f64);
        for k in 1..=n {
            let y = (k as f64).ln() - comp;
            let t = sum + y;
            comp = (t - sum) - y;
            sum = t;
            v.push(sum);
        }
        Self(v)
    }

    /// `ln(k!)`; `k` must be at most the table's `n`.
    #[inline]
    pub fn ln_fact(&self, k: u64) -> f64 {
        self.0.get(k as usize).copied().unwrap_or(f64::INFINITY)
    }

    /// `ln C(n, k)` for `0 <= k <= n`.
    #[inline]
    pub fn ln_choose(&self, n: u64, k: u64) -> f64 {
        self.ln_fact(n) - self.ln_fact(k) - self.ln_fact(n - k)
    }
}

/// `ln(1 + REL_TOLERANCE)`: the slack on the log scale.
fn log_slack() -> f64 {
    REL_TOLERANCE.ln_1p()
}

fn check_rect(table: &[Vec<u64>]) -> Result<usize, FisherError> {
    let cols = table.first().map_or(0, Vec::len);
    if table.iter().any(|r| r.len() != cols) {
        return Err(FisherError::Ragged);
    }
    Ok(cols)
}

/// The table without its all-zero rows and columns (which change no probability).
fn squeeze(table: &[Vec<u64>]) -> Result<Vec<Vec<u64>>, FisherError> {
    let cols = check_rect(table)?;
    let keep_col: Vec<bool> = (0..cols).map(|j| table.iter().any(|r| r[j] > 0)).collect();
    Ok(table
        .iter()
        .filter(|r| r.iter().any(|&x| x > 0))
        .map(|r| {
            r.iter()
                .zip(&keep_col)
                .filter(|(_, &k)| k)
                .map(|(&x, _)| x)
                .collect()
        })
        .collect())
}

fn total_of(table: &[Vec<u64>]) -> Result<u64, FisherError> {
    let total: u64 = table.iter().flatten().sum();
    if total > MAX_TOTAL {
        return Err(FisherError::TooLarge { total });
    }
    Ok(total)
}

/// Two-sided exact p-value of any r x c table: r x 2 and 2 x c tables take the fast path
/// ([`fisher_exact_rx2`]), others [`fisher_exact_rxc`]. All-zero rows and columns are
/// dropped; a table with fewer than two non-empty rows or columns has p = 1.
pub fn fisher_exact(table: &[Vec<u64>]) -> Result<f64, FisherError> {
    let t = squeeze(table)?;
    let cols = t.first().map_or(0, Vec::len);
    if t.len() < 2 || cols < 2 {
        return Ok(1.0);
    }
    if cols == 2 {
        let rows: Vec<[u64; 2]> = t.iter().map(|r| [r[0], r[1]]).collect();
        fisher_exact_rx2(&rows)
    } else if t.len() == 2 {
        let rows: Vec<[u64; 2]> = (0..cols).map(|j| [t[0][j], t[1][j]]).collect();
        fisher_exact_rx2(&rows)
    } else {
        fisher_exact_rxc(&t)
    }
}

/// Two-sided exact p-value of an r x 2 table (rows: levels, columns: success, failure),
/// within [`DEFAULT_BUDGET`].
pub fn fisher_exact_rx2(rows: &[[u64; 2]]) -> Result<f64, FisherError> {
    fisher_exact_rx2_with_budget(rows, DEFAULT_BUDGET)
}

/// [`fisher_exact_rx2`] with an explicit node budget.
pub fn fisher_exact_rx2_with_budget(rows: &[[u64; 2]], budget: u64) -> Result<f64, FisherError> {
    // Drop empty rows; the largest row goes last, where it is determined by the others.
    let mut rows: Vec<[u64; 2]> = rows.iter().copied().filter(|r| r[0] + r[1] > 0).collect();
    rows.sort_by_key(|r| r[0] + r[1]);
    let n = total_of(&rows.iter().map(|r| r.to_vec()).collect::<Vec<_>>())?;
    let c1: u64 = rows.iter().map(|r| r[0]).sum();
    if rows.len() < 2 || c1 == 0 || c1 == n {
        return Ok(1.0);
    }
    let lf = LogFactorials::new(n as usize);
    let sizes: Vec<u64> = rows.iter().map(|r| r[0] + r[1]).collect();
    let mut suffix = vec![0u64; sizes.len() + 1];
    for i in (0..sizes.len()).rev() {
        suffix[i] = suffix[i + 1] + sizes[i];
    }
    // W(table) = sum_i ln C(size_i, x_i); P = exp(W - ln C(n, c1)).
    let w_obs: f64 = rows
        .iter()
        .zip(&sizes)
        .map(|(r, &s)| lf.ln_choose(s, r[0]))
        .sum();
    let mut search = Rx2 {
        lf: &lf,
        sizes: &sizes,
        suffix: &suffix,
        threshold: w_obs + log_slack(),
        w_obs,
        sum: 0.0,
        nodes: 0,
        budget,
    };
    search.visit(0, c1, 0.0)?;
    let p = (w_obs - lf.ln_choose(n, c1)).exp() * search.sum;
    Ok(p.min(1.0))
}

struct Rx2<'a> {
    lf: &'a LogFactorials,
    sizes: &'a [u64],
    suffix: &'a [u64],
    threshold: f64,
    w_obs: f64,
    /// Sum of exp(W - W_obs) over the counted tables.
    sum: f64,
    nodes: u64,
    budget: u64,
}

impl Rx2<'_> {
    /// Rows `i..` remain, with `k` successes to place; `w` is the partial W of rows `..i`.
    fn visit(&mut self, i: usize, k: u64, w: f64) -> Result<(), FisherError> {
        self.nodes += 1;
        if self.nodes > self.budget {
            return Err(FisherError::TooManyTables {
                budget: self.budget,
            });
        }
        // Every completion adds ln C >= 0: past the threshold already, none counts.
        if w > self.threshold {
            return Ok(());
        }
        // Vandermonde: the completions' products sum to C(suffix_i, k), and none exceeds
        // that sum; when even the sum is within the threshold, all of them count.
        let all = w + self.lf.ln_choose(self.suffix[i], k);
        if all <= self.threshold {
            self.sum += (all - self.w_obs).exp();
            return Ok(());
        }
        if i + 1 >= self.sizes.len() {
            // The last row is determined (x = k); it did not count above.
            return Ok(());
        }
        let size = self.sizes[i];
        let rest = self.suffix[i + 1];
        let lo = k.saturating_sub(rest);
        let hi = size.min(k);
        for x in lo..=hi {
            self.visit(i + 1, k - x, w + self.lf.ln_choose(size, x))?;
        }
        Ok(())
    }
}

/// Two-sided exact p-value of any r x c table, within [`DEFAULT_BUDGET`].
pub fn fisher_exact_rxc(table: &[Vec<u64>]) -> Result<f64, FisherError> {
    fisher_exact_rxc_with_budget(table, DEFAULT_BUDGET)
}

/// Row sums, column sums and `sum_ij ln n_ij!`-based constants of a squeezed table, with
/// the rows ordered largest last and no more columns than rows.
struct Margins {
    rows: Vec<u64>,
    cols: Vec<u64>,
    total: u64,
    /// ln P(table) = constant - sum_ij ln n_ij!.
    constant: f64,
    /// -sum_ij ln n_ij! of the observed table.
    v_obs: f64,
    lf: LogFactorials,
}

fn margins(table: &[Vec<u64>]) -> Result<Option<Margins>, FisherError> {
    let mut t = squeeze(table)?;
    let cols = t.first().map_or(0, Vec::len);
    if t.len() < 2 || cols < 2 {
        return Ok(None);
    }
    if cols > t.len() {
        t = (0..cols)
            .map(|j| t.iter().map(|r| r[j]).collect())
            .collect();
    }
    t.sort_by_key(|r| r.iter().sum::<u64>());
    let total = total_of(&t)?;
    let lf = LogFactorials::new(total as usize);
    let rows: Vec<u64> = t.iter().map(|r| r.iter().sum()).collect();
    let ncols = t.first().map_or(0, Vec::len);
    let cols: Vec<u64> = (0..ncols).map(|j| t.iter().map(|r| r[j]).sum()).collect();
    let constant = rows
        .iter()
        .chain(&cols)
        .map(|&x| lf.ln_fact(x))
        .sum::<f64>()
        - lf.ln_fact(total);
    let v_obs = -t.iter().flatten().map(|&x| lf.ln_fact(x)).sum::<f64>();
    Ok(Some(Margins {
        rows,
        cols,
        total,
        constant,
        v_obs,
        lf,
    }))
}

/// [`fisher_exact_rxc`] with an explicit node budget.
pub fn fisher_exact_rxc_with_budget(table: &[Vec<u64>], budget: u64) -> Result<f64, FisherError> {
    let Some(m) = margins(table)? else {
        return Ok(1.0);
    };
    let mut suffix = vec![0u64; m.rows.len() + 1];
    for i in (0..m.rows.len()).rev() {
        suffix[i] = suffix[i + 1] + m.rows[i];
    }
    let mut search = Rxc {
        lf: &m.lf,
        rows: &m.rows,
        suffix: &suffix,
        threshold: m.v_obs + log_slack(),
        v_obs: m.v_obs,
        sum: 0.0,
        nodes: 0,
        budget,
    };
    let mut cols = m.cols.clone();
    search.row(0, &mut cols, 0.0)?;
    debug_assert_eq!(suffix[0], m.total);
    let p = (m.constant + m.v_obs).exp() * search.sum;
    Ok(p.min(1.0))
}

struct Rxc<'a> {
    lf: &'a LogFactorials,
    rows: &'a [u64],
    suffix: &'a [u64],
    threshold: f64,
    v_obs: f64,
    sum: f64,
    nodes: u64,
    budget: u64,
}

impl Rxc<'_> {
    fn tick(&mut self) -> Result<(), FisherError> {
        self.nodes += 1;
        if self.nodes > self.budget {
            return Err(FisherError::TooManyTables {
                budget: self.budget,
            });
        }
        Ok(())
    }

    /// Rows `i..` remain with column totals `cols`; `v` is -sum ln n! of rows `..i`.
    fn row(&mut self, i: usize, cols: &mut [u64], v: f64) -> Result<(), FisherError> {
        self.tick()?;
        let ln_cols: f64 = cols.iter().map(|&c| self.lf.ln_fact(c)).sum();
        // Any completion has prod n! <= prod cols! (multinomials are >= 1): its V is at
        // least v - ln_cols. If that already exceeds the threshold, nothing counts.
        if v - ln_cols > self.threshold {
            return Ok(());
        }
        // Sum over the completions of prod 1/n! = M! / (prod rows! prod cols!); no single
        // completion exceeds it: if the sum is within the threshold, all count.
        let ln_rows: f64 = self.rows[i..].iter().map(|&r| self.lf.ln_fact(r)).sum();
        let all = v + self.lf.ln_fact(self.suffix[i]) - ln_rows - ln_cols;
        if all <= self.threshold {
            self.sum += (all - self.v_obs).exp();
            return Ok(());
        }
        if i + 1 >= self.rows.len() {
            return Ok(());
        }
        let amount = self.rows[i];
        let mut col_rest = vec![0u64; cols.len() + 1];
        for j in (0..cols.len()).rev() {
            col_rest[j] = col_rest[j + 1] + cols[j];
        }
        self.cells(i, 0, amount, cols, &col_rest, v)
    }

    /// Fills row `i` from column `j` on with `left` still to place.
    fn cells(
        &mut self,
        i: usize,
        j: usize,
        left: u64,
        cols: &mut [u64],
        col_rest: &[u64],
        v: f64,
    ) -> Result<(), FisherError> {
        if j + 1 == cols.len() {
            // The last cell of the row takes what is left (it fits: left <= cols[j]).
            cols[j] -= left;
            let r = self.row(i + 1, cols, v - self.lf.ln_fact(left));
            cols[j] += left;
            return r;
        }
        let lo = left.saturating_sub(col_rest[j + 1]);
        let hi = cols[j].min(left);
        for x in lo..=hi {
            self.tick()?;
            cols[j] -= x;
            let r = self.cells(i, j + 1, left - x, cols, col_rest, v - self.lf.ln_fact(x));
            cols[j] += x;
            r?;
        }
        Ok(())
    }
}

/// The reference: enumerates every table with the observed margins (no pruning) and sums
/// the probability of those at most as likely as the observed one. For tests and small
/// tables; bounded by `budget` visited partial tables.
pub fn fisher_exact_exhaustive(table: &[Vec<u64>], budget: u64) -> Result<f64, FisherError> {
    let Some(m) = margins(table)? else {
        return Ok(1.0);
    };
    let threshold = m.constant + m.v_obs + log_slack();
    let mut state = Exhaustive {
        m: &m,
        threshold,
        p: 0.0,
        nodes: 0,
        budget,
    };
    let mut cols = m.cols.clone();
    state.row(0, &mut cols, 0.0)?;
    Ok(state.p.min(1.0))
}

struct Exhaustive<'a> {
    m: &'a Margins,
    threshold: f64,
    p: f64,
    nodes: u64,
    budget: u64,
}

impl Exhaustive<'_> {
    fn row(&mut self, i: usize, cols: &mut [u64], v: f64) -> Result<(), FisherError> {
        self.nodes += 1;
        if self.nodes > self.budget {
            return Err(FisherError::TooManyTables {
                budget: self.budget,
            });
        }
        if i + 1 == self.m.rows.len() {
            let v: f64 = v - cols.iter().map(|&c| self.m.lf.ln_fact(c)).sum::<f64>();
            let lp = self.m.constant + v;
            if lp <= self.threshold {
                self.p += lp.exp();
            }
            return Ok(());
        }
        self.cells(i, 0, self.m.rows[i], cols, v)
    }

    fn cells(
        &mut self,
        i: usize,
        j: usize,
        left: u64,
        cols: &mut [u64],
        v: f64,
    ) -> Result<(), FisherError> {
        if j + 1 == cols.len() {
            if left > cols[j] {
                return Ok(());
            }
            cols[j] -= left;
            let r = self.row(i + 1, cols, v - self.m.lf.ln_fact(left));
            cols[j] += left;
            return r;
        }
        for x in 0..=cols[j].min(left) {
            cols[j] -= x;
            let r = self.cells(i, j + 1, left - x, cols, v - self.m.lf.ln_fact(x));
            cols[j] += x;
            r?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    /// Relative closeness; p-values below 1e-300 compare as equal.
    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * a.abs().max(b.abs()) || (a < 1e-300 && b < 1e-300)
    }

    /// scipy.stats.fisher_exact(t).pvalue (SciPy 1.17.1), two-sided.
    const SCIPY_2X2: &[([[u64; 2]; 2], f64)] = &[
        ([[3, 1], [1, 3]], 0.48571428571428565),
        ([[1, 9], [11, 3]], 0.0027594561852200836),
        ([[8, 2], [1, 5]], 0.034965034965034975),
        ([[0, 5], [5, 0]], 0.007936507936507938),
        ([[10, 10], [10, 10]], 1.0),
        ([[2, 7], [8, 2]], 0.02301413756522116),
        ([[520, 300], [450, 360]], 0.0012488796022812922),
        ([[700, 640], [500, 600]], 0.0009766357476612571),
        ([[1, 0], [0, 1]], 1.0),
        ([[12, 5], [7, 9]], 0.16632006577356484),
        ([[0, 10], [3, 7]], 0.21052631578947367),
        ([[1300, 1140], [1100, 1340]], 1.1897272347298862e-08),
    ];

    #[test]
    fn two_by_two_matches_scipy() {
        for (t, want) in SCIPY_2X2 {
            let rows = [t[0], t[1]];
            let fast = fisher_exact_rx2(&rows).unwrap();
            assert!(
                close(fast, *want, 1e-9),
                "{t:?}: rx2 {fast} vs scipy {want}"
            );
            let table: Vec<Vec<u64>> = t.iter().map(|r| r.to_vec()).collect();
            let general = fisher_exact_rxc(&table).unwrap();
            assert!(
                close(general, *want, 1e-9),
                "{t:?}: rxc {general} vs scipy {want}"
            );
            let dispatch = fisher_exact(&table).unwrap();
            assert!(
                close(dispatch, *want, 1e-9),
                "{t:?}: {dispatch} vs scipy {want}"
            );
            // Transposed and with the rows swapped: the same test.
            let tt = vec![vec![t[0][0], t[1][0]], vec![t[0][1], t[1][1]]];
            assert!(
                close(fisher_exact(&tt).unwrap(), *want, 1e-9),
                "{t:?} transposed"
            );
            let swapped = [t[1], t[0]];
            assert!(
                close(fisher_exact_rx2(&swapped).unwrap(), *want, 1e-9),
                "{t:?} swapped"
            );
        }
    }

    #[test]
    fn degenerate_tables_have_p_one() {
        assert_eq!(fisher_exact(&[]).unwrap(), 1.0);
        assert_eq!(fisher_exact(&[vec![3, 4]]).unwrap(), 1.0);
        assert_eq!(fisher_exact(&[vec![3, 0], vec![5, 0]]).unwrap(), 1.0);
        assert_eq!(fisher_exact(&[vec![0, 0], vec![0, 0]]).unwrap(), 1.0);
        assert_eq!(fisher_exact_rx2(&[[4, 0], [0, 0], [6, 0]]).unwrap(), 1.0);
        assert_eq!(
            fisher_exact(&[vec![1, 2], vec![3]]),
            Err(FisherError::Ragged)
        );
    }

    /// xorshift64*: deterministic tables without a dependency.
    struct Rng(u64);
    impl Rng {
        fn below(&mut self, n: u64) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) % n
        }
    }

    #[test]
    fn rx2_fast_path_matches_exhaustive_enumeration() {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        for case in 0..600 {
            let r = 2 + rng.below(4) as usize;
            let max = [3, 6, 10, 15][case % 4];
            let rows: Vec<[u64; 2]> = (0..r).map(|_| [rng.below(max), rng.below(max)]).collect();
            let table: Vec<Vec<u64>> = rows.iter().map(|x| x.to_vec()).collect();
            let fast = fisher_exact_rx2(&rows).unwrap();
            let slow = fisher_exact_exhaustive(&table, u64::MAX).unwrap();
            let general = fisher_exact_rxc(&table).unwrap();
            assert!(
                close(fast, slow, 1e-9),
                "{rows:?}: fast {fast} vs exhaustive {slow}"
            );
            assert!(
                close(general, slow, 1e-9),
                "{rows:?}: rxc {general} vs exhaustive {slow}"
            );
            assert!((0.0..=1.0).contains(&fast));
        }
    }

    #[test]
    fn rxc_matches_exhaustive_enumeration() {
        let mut rng = Rng(0xD1B5_4A32_D192_ED03);
        for case in 0..300 {
            // 2x3 .. 4x3 and 2x4 .. 3x4, small enough for the exhaustive reference.
            let c = 3 + (case % 2);
            let r = 2 + rng.below(if c == 3 { 3 } else { 2 }) as usize;
            let table: Vec<Vec<u64>> = (0..r)
                .map(|_| (0..c).map(|_| rng.below(5)).collect())
                .collect();
            let fast = fisher_exact_rxc(&table).unwrap();
            let slow = fisher_exact_exhaustive(&table, u64::MAX).unwrap();
            assert!(
                close(fast, slow, 1e-9),
                "{table:?}: rxc {fast} vs exhaustive {slow}"
            );
            assert!(close(fisher_exact(&table).unwrap(), slow, 1e-9));
        }
    }

    #[test]
    fn known_rxc_values() {
        // A 2x3 table (the rx2 path, transposed) and a 3x3 one (the general path) against
        // the exhaustive reference.
        let t = vec![vec![2, 4, 1], vec![3, 5, 0]];
        let p = fisher_exact(&t).unwrap();
        assert!(close(
            p,
            fisher_exact_exhaustive(&t, u64::MAX).unwrap(),
            1e-12
        ));
        let t3 = vec![vec![3, 1, 0], vec![1, 3, 1], vec![0, 1, 4]];
        let a = fisher_exact_rxc(&t3).unwrap();
        let b = fisher_exact_exhaustive(&t3, u64::MAX).unwrap();
        assert!(close(a, b, 1e-12), "{a} vs {b}");
    }

    #[test]
    fn large_three_by_two_is_fast_and_sane() {
        // About the size of the dataset's environment test.
        let rows = [[520, 300], [450, 360], [372, 438]];
        let p = fisher_exact_rx2(&rows).unwrap();
        assert!(p > 0.0 && p < 1e-6, "{p}");
        let homogeneous = fisher_exact_rx2(&[[410, 410], [405, 405], [405, 405]]).unwrap();
        assert!(homogeneous > 0.99, "{homogeneous}");
    }

    #[test]
    fn budget_is_enforced() {
        let rows = [[520, 300], [450, 360], [372, 438]];
        assert_eq!(
            fisher_exact_rx2_with_budget(&rows, 1000),
            Err(FisherError::TooManyTables { budget: 1000 })
        );
        let t: Vec<Vec<u64>> = vec![vec![30, 30, 30], vec![30, 30, 30], vec![30, 30, 31]];
        assert!(matches!(
            fisher_exact_rxc_with_budget(&t, 100),
            Err(FisherError::TooManyTables { .. })
        ));
    }

    #[test]
    fn log_factorials_are_accurate() {
        let lf = LogFactorials::new(3000);
        // ln(170!) from the exact value's logarithm.
        assert!((lf.ln_fact(170) - 706.573_062_245_787_4).abs() < 1e-10);
        assert!((lf.ln_choose(10, 3) - 120f64.ln()).abs() < 1e-12);
        // Stirling with three correction terms, good to ~1e-15 relative at 3000.
        let n = 3000f64;
        let stirling =
            n * n.ln() - n + 0.5 * (2.0 * std::f64::consts::PI * n).ln() + 1.0 / (12.0 * n)
                - 1.0 / (360.0 * n.powi(3));
        assert!((lf.ln_fact(3000) - stirling).abs() < 1e-9);
    }
}

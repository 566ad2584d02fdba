//! Deterministic parallel reductions: the result of a floating-point sum must not depend on
//! how rayon happens to split the work, so the solver is bitwise reproducible for given inputs.
//! Our own because rayon's `sum` and `reduce` combine partial results in whatever order the
//! work was stolen; here the chunks are fixed and combined in index order.

use std::ops::Range;

use rayon::prelude::*;

/// Folds `0..n` in fixed chunks of `chunk` indices in parallel (`fold` gets each chunk's
/// range), then merges the chunks' results in index order. Unlike rayon's `fold`/`reduce`
/// and `sum`, whose grouping follows work stealing, the grouping here depends only on `n` and
/// `chunk`: the same inputs give the same bits on any number of threads. `None` when `n = 0`.
pub fn chunked_reduce<T, F, M>(n: usize, chunk: usize, fold: F, merge: M) -> Option<T>
where
    T: Send,
    F: Fn(Range<usize>) -> T + Sync,
    M: Fn(T, T) -> T,
{
    let chunk = chunk.max(1);
    let parts: Vec<T> = (0..n.div_ceil(chunk))
        .into_par_iter()
        .map(|c| fold(c * chunk..((c + 1) * chunk).min(n)))
        .collect();
    parts.into_iter().reduce(merge)
}

/// [`chunked_reduce`] over a slice the chunks also write: `fold` gets each chunk's first
/// index and its part of `out` (chunks of `chunk` elements), and the results merge in chunk
/// order. `None` when `out` is empty.
pub fn chunked_reduce_mut<E, T, F, M>(out: &mut [E], chunk: usize, fold: F, merge: M) -> Option<T>
where
    E: Send,
    T: Send,
    F: Fn(usize, &mut [E]) -> T + Sync,
    M: Fn(T, T) -> T,
{
    let chunk = chunk.max(1);
    let parts: Vec<T> = out
        .par_chunks_mut(chunk)
        .enumerate()
        .map(|(c, part)| fold(c * chunk, part))
        .collect();
    parts.into_iter().reduce(merge)
}

/// Runs `f` on a fresh pool of `threads` threads: the tests' way of checking that a result
/// has the same bits on any thread count.
#[cfg(test)]
pub(crate) fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
        .install(f)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sum whose value depends on the grouping of its terms in floating point.
    fn terms(n: usize) -> Vec<f64> {
        (0..n)
            .map(|k| {
                let x = (k as f64 * 0.618_033_988_749_895).fract();
                (x - 0.5) * 10f64.powi((k % 13) as i32 - 6)
            })
            .collect()
    }

    fn sum_of(v: &[f64], threads: usize) -> f64 {
        on_threads(threads, || {
            chunked_reduce(v.len(), 1000, |r| v[r].iter().sum::<f64>(), |a, b| a + b).unwrap_or(0.0)
        })
    }

    #[test]
    fn the_same_bits_on_any_number_of_threads() {
        let v = terms(200_003);
        let one = sum_of(&v, 1);
        for threads in [2, 3, 4, 7] {
            for _ in 0..5 {
                assert_eq!(
                    sum_of(&v, threads).to_bits(),
                    one.to_bits(),
                    "{threads} threads"
                );
            }
        }
        // The chunked grouping is a real grouping: it is not the plain left-to-right sum's.
        let plain: f64 = v.iter().sum();
        assert!((plain - one).abs() < 1e-9 * v.len() as f64);
    }

    #[test]
    fn every_index_is_folded_once_in_order() {
        let ranges = chunked_reduce(
            10,
            4,
            |r| vec![r],
            |mut a, b| {
                a.extend(b);
                a
            },
        );
        assert_eq!(ranges, Some(vec![0..4, 4..8, 8..10]));
        assert_eq!(chunked_reduce(0, 4, |r| r.len(), |a, b| a + b), None);
    }

    #[test]
    fn the_mutable_reduction_writes_every_element_once_and_sums_to_the_same_bits() {
        let v = terms(100_001);
        let run = |threads: usize| {
            on_threads(threads, || {
                let mut out = vec![0.0; v.len()];
                let sum = chunked_reduce_mut(
                    &mut out,
                    1000,
                    |start, part| {
                        let mut s = 0.0;
                        for (k, o) in part.iter_mut().enumerate() {
                            *o += v[start + k] * 2.0;
                            s += v[start + k];
                        }
                        s
                    },
                    |a, b| a + b,
                );
                (out, sum.unwrap_or(f64::NAN))
            })
        };
        let (out, one) = run(1);
        assert!(out.iter().zip(&v).all(|(o, x)| *o == 2.0 * x));
        for threads in [2, 3, 5] {
            let (o, s) = run(threads);
            assert_eq!(s.to_bits(), one.to_bits(), "{threads} threads");
            assert!(o == out);
        }
        assert_eq!(
            one.to_bits(),
            sum_of(&v, 1).to_bits(),
            "same grouping as chunked_reduce"
        );
        let mut empty: [f64; 0] = [];
        assert_eq!(
            chunked_reduce_mut(&mut empty, 4, |_, _| 1, |a, b| a + b),
            None
        );
    }
}
